#pragma once
// 2D convolution (cross-correlation, as PyTorch's conv2d) with fused epilogue:
//   out[n, co, y, x] = relu?( bias[co] + residual[n, co, y, x]
//                            + sum_{ci in group(co), i, j} w[co, ci, i, j]
//                                  * in[n, g*Cg + ci, y*sh - ph + i*dh, x*sw - pw + j*dw] )
// zero padding; any kernel size, stride, padding, dilation and groups.
// Shapes: in [N, Cin, H, W], weight [Cout, Cin / groups, KH, KW], bias [Cout] or empty,
// residual [N, Cout, Ho, Wo] or null, out [N, Cout, Ho, Wo] with
//   Ho = (H + 2 ph - dh (KH - 1) - 1) / sh + 1 (and the same for W).
#include <array>
#include <span>
#include <stdexcept>
#include <vector>

#include "kernels/tensor_view.h"

namespace hoplan::kernels {

struct Conv2dParams {
  int stride_h = 1, stride_w = 1;
  int pad_h = 0, pad_w = 0;
  int dilation_h = 1, dilation_w = 1;
  int groups = 1;
  bool relu = false;
};

// Output spatial size; throws std::invalid_argument naming the problem when the
// parameters do not fit the input.
std::array<int, 4> conv2d_output_shape(const std::array<int, 4>& in, const std::array<int, 4>& weight,
                                       const Conv2dParams& p);

// The spec, term by term with double accumulation. Slow; the tests' oracle.
void conv2d_reference_cpu(ConstTensorViewF in, ConstTensorViewF weight, std::span<const float> bias,
                          const ConstTensorViewF* residual, const Conv2dParams& p, TensorViewF out);

// The CPU kernel: per group, im2col (skipped for 1x1 stride-1 convolutions, whose input
// already is the column matrix) and a packed GEMM (kernels/detail/gemm.h) with the epilogue
// fused; `threads` (0 = all cores) over output columns, output channels (small late
// layers) or groups (depthwise and the like).
// `scratch` is reused between calls (no allocation once warm).
struct Conv2dScratch {
  std::vector<float> columns;
};
void conv2d_cpu(ConstTensorViewF in, ConstTensorViewF weight, std::span<const float> bias,
                const ConstTensorViewF* residual, const Conv2dParams& p, TensorViewF out, Conv2dScratch& scratch,
                int threads = 0);

}  // namespace hoplan::kernels
