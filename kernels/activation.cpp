#include "kernels/activation.h"

#include <cmath>
#include <stdexcept>

namespace hoplan::kernels {

void sigmoid_cpu(std::span<const float> in, std::span<float> out) {
  if (in.size() != out.size()) throw std::invalid_argument("sigmoid: in and out sizes differ");
  for (std::size_t i = 0; i < in.size(); ++i) out[i] = 1.0f / (1.0f + std::exp(-in[i]));
}

}  // namespace hoplan::kernels
