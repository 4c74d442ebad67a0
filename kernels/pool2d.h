#pragma once
// Pooling, PyTorch semantics.
//   max_pool2d: out[n, c, y, x] = max over the k x k window at (y*s - p, x*s - p) of the
//               input, padding never wins (as -inf); Ho = (H + 2p - k) / s + 1.
//   global_avg_pool: out[n, c, 0, 0] = mean over H x W (double accumulation).
#include <array>

#include <vector>

#include "kernels/tensor_view.h"

namespace hoplan::kernels {

struct Pool2dParams {
  int kernel = 3, stride = 2, pad = 1;
};

std::array<int, 4> max_pool2d_output_shape(const std::array<int, 4>& in, const Pool2dParams& p);  // throws
// `scratch` (optional) is reused between calls: none allocated once warm.
void max_pool2d_cpu(ConstTensorViewF in, const Pool2dParams& p, TensorViewF out, int threads = 0,
                    std::vector<float>* scratch = nullptr);
void global_avg_pool_cpu(ConstTensorViewF in, TensorViewF out);  // out [N, C, 1, 1]

}  // namespace hoplan::kernels
