#include "kernels/linear.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "kernels/detail/gemm.h"

namespace hoplan::kernels {

void linear_cpu(ConstTensorViewF in, ConstTensorViewF weight, std::span<const float> bias, bool relu, TensorViewF out) {
  const int n = in.n(), features = in.c() * in.h() * in.w(), outputs = weight.n();
  if (weight.c() * weight.h() * weight.w() != features || out.shape != std::array<int, 4>{n, outputs, 1, 1} ||
      (!bias.empty() && static_cast<int>(bias.size()) != outputs)) {
    throw std::invalid_argument("linear: expected weight [O, " + std::to_string(features) + "], bias [O] or none, out [" +
                                std::to_string(n) + ", O, 1, 1]");
  }
  for (int b = 0; b < n; ++b) {
    // out_b (O x 1) = W (O x I) * in_b (I x 1)
    gemm(outputs, 1, features, weight.data, features, in.data + static_cast<std::size_t>(b) * features, 1,
         out.data + static_cast<std::size_t>(b) * outputs, 1);
    float* o = out.data + static_cast<std::size_t>(b) * outputs;
    for (int j = 0; j < outputs; ++j) {
      if (!bias.empty()) o[j] += bias[static_cast<std::size_t>(j)];
      if (relu) o[j] = std::max(o[j], 0.0f);
    }
  }
}

}  // namespace hoplan::kernels
