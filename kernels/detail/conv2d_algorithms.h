#pragma once
// The CPU conv2d's algorithms (kernels/conv2d.h says which layer takes which), one file
// each beside this header: conv2d_small_groups.cpp (im2col + small-tile GEMM),
// conv2d_pointwise.cpp (1x1: the packed GEMM), conv2d_phase_grid.cpp (every other shape),
// conv2d_direct.cpp (the neck's and heads' 8 x 48 tiles, with the fused 1x1 tail),
// conv2d_winograd.cpp (3x3 stride 1: F(4x4, 3x3) or F(2x2, 3x3) on either register tile).
// kernels/conv2d.cpp holds the reference, the checks, the packing and the dispatch.
#include <algorithm>
#include <array>
#include <atomic>
#include <cstddef>
#include <mutex>
#include <span>
#include <vector>

#include "kernels/activation.h"
#include "kernels/conv2d.h"

namespace hoplan::kernels::detail {

constexpr int kMinRowsPerThread = 16;  // output channels worth a thread of their own
constexpr int kMinPackedRows = 8;      // output channels per group worth a 14-row register tile
constexpr int kMaxDirectRows = 32;     // beyond, a packed block serves enough tiles to pay for itself
// Pixel ranges per thread: the pool hands chunks out as threads free up, so a core slowed
// by a neighbour (or a costlier edge) does not hold the others back.
constexpr int kChunksPerThread = 4;
constexpr int kBlockPanels = 8;  // B panels packed per block: 8 x 32 pixels x kc (256 KiB, L2)

// Winograd F(m x m, 3x3), m = 2 or 4: 3x3 kernels, stride and dilation 1, one group, >= 8
// output and >= 64 input channels (each of its GEMMs is C deep: shallower, storing the
// register tiles costs more than the multiplies saved; the neck's 32-channel layers
// measured 1.4-2x slower at F(2x2)).
constexpr int kMinWinogradDepth = 64;
constexpr double kMaxWinogradCost = 5.4;  // of the direct sum's 9 (conv2d_winograd.cpp)
bool has_winograd_form(const std::array<int, 4>& weight, const Conv2dParams& p);
// The tile size m for a layer of this output (2 or 4), or 0 where Winograd would not pay:
// the fewer multiplies per output pixel, counting the register tiles' slots that the
// layer's tiles leave empty and the tiles' pixels outside the output.
int winograd_tile(int ho, int wo, int out_channels);
// The transformed weights U_xi = (G g G^T)[xi] of one tile size, for the 14 x 32 register
// tiles (`packed`) or, for <= 32 output channels, the 8 x 48 ones (`direct`).
struct WinogradForm {
  std::vector<PackedA> packed;
  std::vector<DirectA> direct;
  std::atomic<bool> ready{false};
};
struct WinogradForms {  // F(2x2) and F(4x4), each packed on first use (a layer runs at one size)
  std::mutex mutex;
  std::array<WinogradForm, 2> form;
};
const WinogradForm& winograd_form(const Conv2dPackedWeights& packed, ConstTensorViewF weight, int m);
// Whether conv2d_cpu may take the Winograd kernel (on unless env HOPLAN_CONV_WINOGRAD=0;
// tests turn it off to run the other algorithms on 3x3 layers).
void allow_winograd(bool on);
bool winograd_allowed();

inline bool has_direct_form(const std::array<int, 4>& weight, const Conv2dParams& p) {
  const int cg_out = weight[0] / p.groups;
  return p.stride_w == 1 && cg_out >= kMinPackedRows && cg_out <= kMaxDirectRows;
}

// The sigmoid of the heads, on rows just stored (still in cache): rows x n floats, ld apart.
inline void sigmoid_rows(float* c, std::size_t ld, int rows, int n) {
  for (int r = 0; r < rows; ++r) {
    const std::span<float> row(c + static_cast<std::size_t>(r) * ld, static_cast<std::size_t>(n));
    sigmoid_cpu(row, row);
  }
}

// How a layer's register tiles are shared out: ranges of pixel tiles (several per thread)
// when there are plenty, else ranges of output-channel panels (the small late layers).
struct TileSplit {
  bool by_pixels;
  int chunks, tiles, panels;
  TileSplit(int n_tiles, int m_panels, int threads)
      : by_pixels(n_tiles >= 4 * threads || m_panels < threads),
        chunks(std::max(1, std::min(by_pixels ? kChunksPerThread * threads : threads, by_pixels ? n_tiles : m_panels))),
        tiles(n_tiles),
        panels(m_panels) {}
  // Chunk t's tiles [t0, t1) and panels [m0, m1).
  std::array<int, 4> range(int t) const {
    auto part = [&](int n, int k) { return static_cast<int>(static_cast<long>(n) * k / chunks); };
    return by_pixels ? std::array<int, 4>{part(tiles, t), part(tiles, t + 1), 0, panels}
                     : std::array<int, 4>{0, tiles, part(panels, t), part(panels, t + 1)};
  }
};


// Image n, group g: where its input planes, output planes, residual and bias start.
struct GroupSlice {
  const float* src;
  float* out;
  const float* residual;
  const float* bias;
};
inline GroupSlice group_slice(ConstTensorViewF in, TensorViewF out, const ConstTensorViewF* residual,
                       std::span<const float> bias, int n, int g, int cg_in, int cg_out) {
  const std::size_t in_plane = static_cast<std::size_t>(in.h()) * in.w(), out_plane = static_cast<std::size_t>(out.h()) * out.w();
  const std::size_t first = static_cast<std::size_t>(n) * out.c() + static_cast<std::size_t>(g) * cg_out;
  return {in.data + (static_cast<std::size_t>(n) * in.c() + static_cast<std::size_t>(g) * cg_in) * in_plane,
          out.data + first * out_plane, residual ? residual->data + first * out_plane : nullptr,
          bias.empty() ? nullptr : bias.data() + static_cast<std::size_t>(g) * cg_out};
}

// The most window rows the direct kernel's upsampled input keeps ((kh - 1) dilation + 1).
inline constexpr int kMaxWindowRing = 16;

// The direct kernel's fused 1x1 tail (conv2d_with_tail_cpu).
struct DirectTail {
  const DirectA* a;
  std::span<const float> bias;
  bool relu, sigmoid;
  int channels;
};

// Each: one call per layer, shapes already checked, threads > 0.
void conv2d_small_groups(ConstTensorViewF in, ConstTensorViewF weight, std::span<const float> bias,
                         const ConstTensorViewF* residual, const Conv2dParams& p, TensorViewF out,
                         Conv2dScratch& scratch, int threads);
void conv2d_pointwise(ConstTensorViewF in, const Conv2dPackedWeights& packed, std::span<const float> bias,
                      const ConstTensorViewF* residual, const Conv2dParams& p, TensorViewF out, Conv2dScratch& scratch,
                      int threads);
void conv2d_phase_grid(ConstTensorViewF in, const Conv2dPackedWeights& packed, std::span<const float> bias,
                       const ConstTensorViewF* residual, const Conv2dParams& p, TensorViewF out, Conv2dScratch& scratch,
                       int threads);
void conv2d_direct(ConstTensorViewF in, const Conv2dPackedWeights& packed, std::span<const float> bias,
                   const ConstTensorViewF* residual, const Conv2dParams& p, TensorViewF out, Conv2dScratch& scratch,
                   int threads, const DirectTail* tail = nullptr, bool upsampled_input = false);
void conv2d_winograd(ConstTensorViewF in, ConstTensorViewF weight, const Conv2dPackedWeights& packed,
                     std::span<const float> bias, const ConstTensorViewF* residual, const Conv2dParams& p,
                     TensorViewF out, Conv2dScratch& scratch, int threads, int m);

}  // namespace hoplan::kernels::detail
