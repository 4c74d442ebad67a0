// conv2d on the grid of the input's phases (conv2d_algorithms.h).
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

// d = s + b (+ r), then ReLU: the phase grid's rows copied out.
HOPLAN_SIMD_CLONES
void row_epilogue(const float* s, float b, const float* r, bool relu, int n, float* d) {
  if (r) {
    for (int x = 0; x < n; ++x) d[x] = s[x] + b + r[x];
  } else {
    for (int x = 0; x < n; ++x) d[x] = s[x] + b;
  }
  if (relu) {
    for (int x = 0; x < n; ++x) d[x] = std::max(d[x], 0.0f);
  }
}

}  // namespace

// Convolutions on the grid of their input's phases (conv2d.h): phase (a, b) of the
// zero-padded input holds its rows a, a + sh, ... and columns b, b + sw, ...; tap (ci, i,
// j) of output pixel (y, x) is then phase (i dh mod sh, j dw mod sw) at row y + i dh / sh,
// column x + j dw / sw: one constant offset for all pixels q = y wq + x. Tile sums go to
// scratch.grid [cg_out x ho wq], then rows out with bias, residual and activation.
void conv2d_phase_grid(ConstTensorViewF in, const Conv2dPackedWeights& packed, std::span<const float> bias,
                 const ConstTensorViewF* residual, const Conv2dParams& p, TensorViewF out, Conv2dScratch& scratch,
                 int threads) {
  using detail::kMr;
  using detail::kNr;
  const int kh = packed.shape[2], kw = packed.shape[3];
  const int cg_in = packed.shape[1], cg_out = packed.shape[0] / p.groups;
  const int h = in.h(), w = in.w(), ho = out.h(), wo = out.w(), cols = ho * wo;
  const int sh = p.stride_h, sw = p.stride_w;
  const int hq = (h + 2 * p.pad_h + sh - 1) / sh, wq = (w + 2 * p.pad_w + sw - 1) / sw;  // one phase
  const std::size_t phase = static_cast<std::size_t>(hq) * wq;
  const std::size_t channel = phase * sh * sw;
  const int grid = ho * wq;  // output pixels on the phase grid, wq - wo of each row unused
  const int k = cg_in * kh * kw;
  auto phase_used = [&](int a, int b) {
    for (int i = 0; i < kh; ++i)
      for (int j = 0; j < kw; ++j)
        if ((i * p.dilation_h) % sh == a && (j * p.dilation_w) % sw == b) return true;
    return false;
  };
  // Slack past the last channel: the last tile reads kNr floats from its last tap.
  const std::size_t slack = kNr + static_cast<std::size_t>(wq);
  scratch.phases.resize(static_cast<std::size_t>(cg_in) * channel + slack);
  std::fill(scratch.phases.end() - static_cast<std::ptrdiff_t>(slack), scratch.phases.end(), 0.0f);
  scratch.grid.resize(static_cast<std::size_t>(cg_out) * grid);
  scratch.offsets.resize(static_cast<std::size_t>(k));
  for (int ci = 0, t = 0; ci < cg_in; ++ci) {
    for (int i = 0; i < kh; ++i) {
      for (int j = 0; j < kw; ++j, ++t) {
        const int ii = i * p.dilation_h, jj = j * p.dilation_w;
        scratch.offsets[static_cast<std::size_t>(t)] =
            static_cast<int>(ci * channel + static_cast<std::size_t>((ii % sh) * sw + jj % sw) * phase) + (ii / sh) * wq + jj / sw;
      }
    }
  }
  const int n_tiles = (grid + kNr - 1) / kNr;
  const int m_panels = (cg_out + kMr - 1) / kMr;
  const TileSplit split(n_tiles, m_panels, threads);
  const int chunks = split.chunks;
  for (int n = 0; n < in.n(); ++n) {
    for (int g = 0; g < p.groups; ++g) {
      const GroupSlice slice = group_slice(in, out, residual, bias, n, g, cg_in, cg_out);
      const float* src = slice.src;
      float* padded = scratch.phases.data();
      parallel_for(cg_in, threads, [&](int c) {
        const float* plane = src + static_cast<std::size_t>(c) * h * w;
        for (int a = 0; a < sh; ++a) {
          for (int b = 0; b < sw; ++b) {
            if (!phase_used(a, b)) continue;
            float* dst = padded + c * channel + static_cast<std::size_t>(a * sw + b) * phase;
            // Columns v with 0 <= v sw + b - pw < w.
            const int v_lo = std::clamp((p.pad_w - b + sw - 1) / sw, 0, wq);
            const int v_hi = std::clamp((w + p.pad_w - b + sw - 1) / sw, v_lo, wq);
            for (int u = 0; u < hq; ++u) {
              float* row = dst + static_cast<std::size_t>(u) * wq;
              const int yy = u * sh + a - p.pad_h;
              if (yy < 0 || yy >= h) {
                std::fill(row, row + wq, 0.0f);
                continue;
              }
              const float* s = plane + static_cast<std::size_t>(yy) * w + (v_lo * sw + b - p.pad_w);
              std::fill(row, row + v_lo, 0.0f);
              if (sw == 1) {
                std::memcpy(row + v_lo, s, sizeof(float) * static_cast<std::size_t>(v_hi - v_lo));
              } else {
                for (int v = v_lo; v < v_hi; ++v) row[v] = s[(v - v_lo) * sw];
              }
              std::fill(row + v_hi, row + wq, 0.0f);
            }
          }
        }
      });
      const detail::PackedA& a = packed.per_group[static_cast<std::size_t>(g)];
      float* sums = scratch.grid.data();
      parallel_chunks(chunks, threads, [&](int t) {
        const auto [tp0, tp1, mp0, mp1] = split.range(t);
        for (int tb0 = tp0; tb0 < tp1; tb0 += kBlockPanels) {
          const int tb1 = std::min(tp1, tb0 + kBlockPanels);
          // The next block's leading tap row of every channel (see conv2d_direct).
          for (int ci = 0; ci < cg_in && tb1 < tp1; ++ci) {
            const float* row = padded + scratch.offsets[static_cast<std::size_t>((ci + 1) * kh * kw - 1)] +
                               static_cast<std::size_t>(tb1) * kNr;
            for (int x = 0; x < kBlockPanels * kNr; x += 16) __builtin_prefetch(row + x);
          }
          for (int blk = 0; blk < a.blocks(); ++blk) {
            const int k0 = a.k_begin[static_cast<std::size_t>(blk)];
            const int kc = a.k_begin[static_cast<std::size_t>(blk) + 1] - k0;
            for (int mp = mp0; mp < mp1; ++mp) {
              const int row0 = mp * kMr, mr = std::min(kMr, cg_out - row0);
              for (int q = tb0; q < tb1; ++q) {
                const int col = q * kNr;
                detail::offset_tile(kc, a.panel(blk, mp), padded + col, scratch.offsets.data() + k0,
                                    sums + static_cast<std::size_t>(row0) * grid + col, grid, mr, std::min(kNr, grid - col),
                                    blk > 0);
              }
            }
          }
        }
      });
      parallel_for(cg_out, threads, [&](int co) {
        const float b = slice.bias ? slice.bias[co] : 0.0f;
        for (int y = 0; y < ho; ++y) {
          const std::size_t at = static_cast<std::size_t>(co) * cols + static_cast<std::size_t>(y) * wo;
          const float* s = sums + static_cast<std::size_t>(co) * grid + static_cast<std::size_t>(y) * wq;
          float* d = slice.out + at;
          const float* r = slice.residual ? slice.residual + at : nullptr;
          row_epilogue(s, b, r, p.relu, wo, d);
          if (p.sigmoid) sigmoid_rows(d, 0, 1, wo);
        }
      });
    }
  }
}

}  // namespace hoplan::kernels::detail
