#pragma once
// Element-wise activations, PyTorch semantics. In place (in == out) is allowed.
//   sigmoid: 1 / (1 + exp(-x))
#include <span>

namespace hoplan::kernels {

void sigmoid_cpu(std::span<const float> in, std::span<float> out);

}  // namespace hoplan::kernels
