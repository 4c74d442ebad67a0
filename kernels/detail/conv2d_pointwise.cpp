// conv2d, 1x1 stride 1: the packed GEMM (conv2d_algorithms.h).
#include <algorithm>
#include <cmath>
#include <cstring>

#include "kernels/detail/conv2d_algorithms.h"
#include "kernels/detail/gemm.h"
#include "kernels/detail/packed_gemm.h"
#include "kernels/detail/parallel.h"
#include "kernels/detail/simd.h"

namespace hoplan::kernels::detail {

namespace {

// Rows [k0, k0 + kc) (input channels) x pixels [col0, col0 + nr) of a 1x1 stride-1
// convolution's input into a kc x kNr panel, zero columns past nr.
void pack_pointwise(const float* planes, std::size_t plane, int k0, int kc, int col0, int nr, float* dst) {
  using detail::kNr;
  for (int kk = 0; kk < kc; ++kk) {
    float* row = dst + kk * kNr;
    std::memcpy(row, planes + (k0 + kk) * plane + col0, sizeof(float) * static_cast<std::size_t>(nr));
    std::fill(row + nr, row + kNr, 0.0f);
  }
}

}  // namespace

// 1x1 stride-1 convolutions: the packed GEMM, each packed input block serving every
// output channel's tiles.
void conv2d_pointwise(ConstTensorViewF in, const Conv2dPackedWeights& packed, std::span<const float> bias,
                      const ConstTensorViewF* residual, const Conv2dParams& p, TensorViewF out, Conv2dScratch& scratch,
                      int threads) {
  using detail::kMr;
  using detail::kNr;
  const int cg_in = packed.shape[1], cg_out = packed.shape[0] / p.groups;
  const std::size_t plane = static_cast<std::size_t>(in.h()) * in.w();
  const int cols = out.h() * out.w();
  const int n_panels = (cols + kNr - 1) / kNr;
  const int m_panels = (cg_out + kMr - 1) / kMr;
  // Output pixels when there are plenty, else output channels (small late layers).
  const TileSplit split(n_panels, m_panels, threads);
  const int chunks = split.chunks;
  const std::size_t block_floats = static_cast<std::size_t>(detail::kKc) * kBlockPanels * kNr;
  if (scratch.panels.size() < block_floats * static_cast<std::size_t>(chunks)) scratch.panels.resize(block_floats * chunks);
  for (int n = 0; n < in.n(); ++n) {
    for (int g = 0; g < p.groups; ++g) {
      // Named, not a structured binding: clang before 16 cannot capture bindings in a lambda.
      const GroupSlice slice = group_slice(in, out, residual, bias, n, g, cg_in, cg_out);
      const float* src = slice.src;
      float* c = slice.out;
      const float* res = slice.residual;
      const float* b = slice.bias;
      const detail::PackedA& a = packed.per_group[static_cast<std::size_t>(g)];
      parallel_chunks(chunks, threads, [&](int t) {
        float* panels = scratch.panels.data() + block_floats * static_cast<std::size_t>(t);
        const auto [np0, np1, mp0, mp1] = split.range(t);
        for (int nb0 = np0; nb0 < np1; nb0 += kBlockPanels) {
          const int nb1 = std::min(np1, nb0 + kBlockPanels);
          for (int blk = 0; blk < a.blocks(); ++blk) {
            const int k0 = a.k_begin[static_cast<std::size_t>(blk)];
            const int kc = a.k_begin[static_cast<std::size_t>(blk) + 1] - k0;
            for (int q = nb0; q < nb1; ++q) {
              pack_pointwise(src, plane, k0, kc, q * kNr, std::min(kNr, cols - q * kNr),
                             panels + static_cast<std::size_t>(q - nb0) * kc * kNr);
            }
            const bool last = blk + 1 == a.blocks();
            for (int mp = mp0; mp < mp1; ++mp) {
              const int row0 = mp * kMr, mr = std::min(kMr, cg_out - row0);
              for (int q = nb0; q < nb1; ++q) {
                const int col = q * kNr;
                const std::size_t at = static_cast<std::size_t>(row0) * cols + col;
                const detail::Epilogue e{b, res ? res + at : nullptr, p.relu};
                detail::micro_tile(kc, a.panel(blk, mp), panels + static_cast<std::size_t>(q - nb0) * kc * kNr, c + at,
                                   cols, mr, std::min(kNr, cols - col), blk > 0, last, e, row0);
                if (last && p.sigmoid) sigmoid_rows(c + at, static_cast<std::size_t>(cols), mr, std::min(kNr, cols - col));
              }
            }
          }
        }
      });
    }
  }
}

}  // namespace hoplan::kernels::detail
