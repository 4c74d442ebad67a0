#pragma once
// 2D convolution (cross-correlation, as PyTorch's conv2d) with fused epilogue:
//   out[n, co, y, x] = act( bias[co] + residual[n, co, y, x]
//                            + sum_{ci in group(co), i, j} w[co, ci, i, j]
//                                  * in[n, g*Cg + ci, y*sh - ph + i*dh, x*sw - pw + j*dw] )
// with act = ReLU, sigmoid (1 / (1 + exp(-x)), the heads') or none; zero padding; any
// kernel size, stride, padding, dilation and groups.
// Shapes: in [N, Cin, H, W], weight [Cout, Cin / groups, KH, KW], bias [Cout] or empty,
// residual [N, Cout, Ho, Wo] or null, out [N, Cout, Ho, Wo] with
//   Ho = (H + 2 ph - dh (KH - 1) - 1) / sh + 1 (and the same for W).
#include <array>
#include <memory>
#include <span>
#include <stdexcept>
#include <vector>

#include "kernels/detail/packed_gemm.h"
#include "kernels/tensor_view.h"

namespace hoplan::kernels {

struct Conv2dParams {
  int stride_h = 1, stride_w = 1;
  int pad_h = 0, pad_w = 0;
  int dilation_h = 1, dilation_w = 1;
  int groups = 1;
  bool relu = false;
  bool sigmoid = false;  // not with relu
};

// Output spatial size; throws std::invalid_argument naming the problem when the
// parameters do not fit the input.
std::array<int, 4> conv2d_output_shape(const std::array<int, 4>& in, const std::array<int, 4>& weight,
                                       const Conv2dParams& p);

// The spec, term by term with double accumulation. Slow; the tests' oracle.
void conv2d_reference_cpu(ConstTensorViewF in, ConstTensorViewF weight, std::span<const float> bias,
                          const ConstTensorViewF* residual, const Conv2dParams& p, TensorViewF out);

// Weights packed for the CPU kernel, one matrix per group: pack once at load and pass to
// conv2d_cpu (packing a 3x3 512 -> 512 layer is a 9 MB copy). Layers the direct kernel
// may take (stride 1 along rows, 8..32 output channels per group) also get its layout.
// 3x3 stride-1 layers get a place for the Winograd kernel's transformed weights, packed
// on the first call at each tile size the layer's output takes (16/9 or 4x the weights;
// copies of these packed weights share it).
namespace detail {
struct WinogradForms;
}
struct Conv2dPackedWeights {
  std::array<int, 4> shape{0, 0, 0, 0};
  int groups = 0;
  std::vector<detail::PackedA> per_group;
  std::vector<detail::DirectA> direct_per_group;
  std::shared_ptr<detail::WinogradForms> winograd;
};
Conv2dPackedWeights conv2d_pack_weights(ConstTensorViewF weight, const Conv2dParams& p);

// The CPU kernel, per group, on 14 x 32 (channels x pixels) register tiles of
// kernels/detail/packed_gemm.h, bias / residual / activation fused:
//  - 1x1 stride 1: a packed GEMM, weights x input blocks packed to fit L2, each block
//    serving every output channel;
//  - every other shape: the "phase grid". Phase (a, b) of the zero-padded input holds its
//    rows a, a + sh, ... and columns b, b + sw, ...; on that grid each tap of every output
//    pixel is one constant offset, so patch rows are read in place (no im2col, no
//    packing), and the grid's few extra columns are dropped as rows are copied out;
//  - rows of >= 48 output pixels in layers with 8..32 output channels per group and
//    stride 1 along rows (the neck and heads): the direct kernel, 8 x 48 tiles reading
//    the image itself, its next rows prefetched;
//  - 3x3, stride 1, one group, >= 64 input channels, with enough output tiles to fill the
//    register tiles: Winograd's F(4x4, 3x3) or F(2x2, 3x3), 36 multiplies per 4x4 tile and
//    channel pair instead of 144, or 16 per 2x2 instead of 36
//    (kernels/detail/conv2d_winograd.cpp);
//  - groups with fewer than 8 output channels (depthwise and the like): im2col and a
//    small-tile GEMM, threads over groups.
// `threads` (0 = all cores) split output pixels, or output channels when the image is
// small. `packed` may be null (the weights are then packed per call); scratch is reused
// between calls (no allocation once warm).
struct Conv2dScratch {
  std::vector<float> columns;  // im2col (small-group path)
  std::vector<float> phases;   // phase-grid kernel: the padded input's phases
  std::vector<float> panels;   // packed input blocks (direct kernel: edge rows), one per thread
  std::vector<int> offsets;    // in-place kernels: tap offsets
  std::vector<float> grid;     // phase-grid kernel: tile sums on the grid
  Conv2dPackedWeights packed;  // when the caller passes none
};
void conv2d_cpu(ConstTensorViewF in, ConstTensorViewF weight, std::span<const float> bias,
                const ConstTensorViewF* residual, const Conv2dParams& p, TensorViewF out, Conv2dScratch& scratch,
                int threads = 0, const Conv2dPackedWeights* packed = nullptr);

// A 1x1 convolution applied to conv2d's output tile by tile while it is in cache (the
// heads' pattern: conv -> ReLU -> 1x1 -> sigmoid), the first output never written:
//   out = act_tail( tail.bias + tail.weight * act( bias + weight (*) in ) )
// tail.weight is [C2, Cout, 1, 1]; out is [N, C2, Ho, Wo]. Fused for the direct kernel's
// shapes (groups 1, 8..32 output channels, rows of >= 48 pixels, stride 1 along rows);
// elsewhere the two convolutions run one after the other through scratch.
struct Conv2dTail {
  ConstTensorViewF weight;
  std::span<const float> bias;
  Conv2dParams params;  // 1x1: only relu / sigmoid are read
  const Conv2dPackedWeights* packed = nullptr;  // of weight, with params
};
struct Conv2dTailScratch {
  Conv2dScratch first, second;
  std::vector<float> intermediate;  // the unfused fallback's first output
  std::vector<float> upsampled;     // conv2d_upsampled_cpu's unfused fallback: the upsampled input,
  std::vector<float> upsample_rows;  // and upsample2x_cpu's row buffers for it
};
void conv2d_with_tail_cpu(ConstTensorViewF in, ConstTensorViewF weight, std::span<const float> bias,
                          const Conv2dParams& p, const Conv2dTail& tail, TensorViewF out, Conv2dTailScratch& scratch,
                          int threads = 0, const Conv2dPackedWeights* packed = nullptr);

// conv2d (with a 1x1 tail when `tail` is given) of upsample2x(in, bilinear), the input
// [N, C, 2H, 2W] never written: the direct kernel makes the upsampled rows its output rows
// read as it goes (the neck's last levels: upsample to 224 and 448 px, then a 3x3). The
// result is conv2d_cpu / conv2d_with_tail_cpu of upsample2x_cpu(in) to the bit. Fused for
// the direct kernel's shapes (see conv2d_with_tail_cpu); elsewhere the upsampled input is
// made in scratch first.
void conv2d_upsampled_cpu(ConstTensorViewF in, ConstTensorViewF weight, std::span<const float> bias,
                          const Conv2dParams& p, const Conv2dTail* tail, TensorViewF out, Conv2dTailScratch& scratch,
                          int threads = 0, const Conv2dPackedWeights* packed = nullptr);

}  // namespace hoplan::kernels
