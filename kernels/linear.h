#pragma once
// Fully connected layer, PyTorch semantics:
//   out[n, o] = bias[o] + sum_i weight[o, i] * in[n, i]   (in [N, I] as [N, I, 1, 1])
#include <span>

#include "kernels/tensor_view.h"

namespace hoplan::kernels {

// in [N, I, 1, 1] (any [N, C, H, W] is read as I = C * H * W), weight [O, I, 1, 1],
// bias [O] or empty, out [N, O, 1, 1]; optional ReLU.
void linear_cpu(ConstTensorViewF in, ConstTensorViewF weight, std::span<const float> bias, bool relu, TensorViewF out);

}  // namespace hoplan::kernels
