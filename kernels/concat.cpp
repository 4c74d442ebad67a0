#include "kernels/concat.h"

#include <algorithm>
#include <stdexcept>

namespace hoplan::kernels {

void concat_channels_cpu(ConstTensorViewF a, ConstTensorViewF b, TensorViewF out) {
  if (a.n() != b.n() || a.h() != b.h() || a.w() != b.w() ||
      out.shape != std::array<int, 4>{a.n(), a.c() + b.c(), a.h(), a.w()}) {
    throw std::invalid_argument("concat: inputs must agree in N, H, W and out be [N, Ca + Cb, H, W]");
  }
  const std::size_t plane = static_cast<std::size_t>(a.h()) * a.w();
  for (int n = 0; n < a.n(); ++n) {
    float* dst = out.data + static_cast<std::size_t>(n) * out.c() * plane;
    dst = std::copy_n(a.data + static_cast<std::size_t>(n) * a.c() * plane, a.c() * plane, dst);
    std::copy_n(b.data + static_cast<std::size_t>(n) * b.c() * plane, b.c() * plane, dst);
  }
}

}  // namespace hoplan::kernels
