// conv2d, the direct kernel (conv2d_algorithms.h).
#include <algorithm>
#include <cmath>
#include <cstring>

#include "kernels/detail/conv2d_algorithms.h"
#include "kernels/detail/gemm.h"
#include "kernels/detail/packed_gemm.h"
#include "kernels/detail/parallel.h"
#include "kernels/detail/simd.h"

namespace hoplan::kernels::detail {

// The direct kernel over one group: threads over (output row, 48-pixel segment) items.
// Interior items read the image in place; items whose taps leave it first copy their
// input rows, zero-padded, into a per-thread edge buffer.
// With `tail`, each item's tile goes to a per-chunk buffer instead of `out`, and the
// tail's 1x1 convolution of it is what is stored (into out, then [N, C2, Ho, Wo]).
void conv2d_direct(ConstTensorViewF in, const Conv2dPackedWeights& packed, std::span<const float> bias,
                   const ConstTensorViewF* residual, const Conv2dParams& p, TensorViewF out, Conv2dScratch& scratch,
                   int threads, const DirectTail* tail) {
  using detail::kDirectMr;
  using detail::kDirectNr;
  const int kh = packed.shape[2], kw = packed.shape[3];
  const int cg_in = packed.shape[1], cg_out = packed.shape[0] / p.groups;
  const int h = in.h(), w = in.w(), ho = out.h(), wo = out.w(), cols = ho * wo;
  const int k = cg_in * kh * kw;
  const int span = kDirectNr + (kw - 1) * p.dilation_w;  // input columns one item reads per tap row
  const int segments = (wo + kDirectNr - 1) / kDirectNr;
  const int items = ho * segments;
  const int chunks = std::max(1, std::min(kChunksPerThread * threads, items));
  const std::size_t edge_floats = static_cast<std::size_t>(cg_in) * kh * span;
  const std::size_t tile_floats = tail ? static_cast<std::size_t>(cg_out) * kDirectNr : 0;
  const std::size_t chunk_floats = edge_floats + tile_floats;
  if (scratch.panels.size() < chunk_floats * static_cast<std::size_t>(chunks)) scratch.panels.resize(chunk_floats * chunks);
  // Tap offsets: in the image (plane ci, row i dh, column j dw), in the edge rows, and
  // the tail's (channel c of the tile buffer).
  scratch.offsets.resize(2 * static_cast<std::size_t>(k) + static_cast<std::size_t>(cg_out));
  int* in_image = scratch.offsets.data();
  int* in_edge = in_image + k;
  int* in_tile = in_edge + k;
  for (int c = 0; c < cg_out; ++c) in_tile[c] = c * kDirectNr;
  for (int ci = 0, t = 0; ci < cg_in; ++ci) {
    for (int i = 0; i < kh; ++i) {
      for (int j = 0; j < kw; ++j, ++t) {
        in_image[t] = (ci * h + i * p.dilation_h) * w + j * p.dilation_w;
        in_edge[t] = (ci * kh + i) * span + j * p.dilation_w;
      }
    }
  }
  const int m_panels = (cg_out + kDirectMr - 1) / kDirectMr;
  for (int n = 0; n < in.n(); ++n) {
    for (int g = 0; g < p.groups; ++g) {
      // Named, not a structured binding: clang before 16 cannot capture bindings in a lambda.
      const GroupSlice slice = group_slice(in, out, residual, bias, n, g, cg_in, cg_out);
      const float* src = slice.src;
      float* c = slice.out;
      const float* res = slice.residual;
      const float* b = slice.bias;
      const detail::DirectA& a = packed.direct_per_group[static_cast<std::size_t>(g)];
      parallel_for(chunks, chunks, [&](int t) {
        float* edge = scratch.panels.data() + chunk_floats * static_cast<std::size_t>(t);
        float* tile = edge + edge_floats;
        const int i0 = static_cast<int>(static_cast<long>(items) * t / chunks);
        const int i1 = static_cast<int>(static_cast<long>(items) * (t + 1) / chunks);
        for (int item = i0; item < i1; ++item) {
          const int y = item / segments, x0 = (item % segments) * kDirectNr;
          const int nr = std::min(kDirectNr, wo - x0);
          const int yy0 = y * p.stride_h - p.pad_h, xx0 = x0 - p.pad_w;
          const bool interior = yy0 >= 0 && yy0 + (kh - 1) * p.dilation_h < h && xx0 >= 0 && xx0 + span <= w;
          // The one input row the next output row adds, from every plane: 32+ rows a
          // plane apart are more streams than the hardware prefetcher follows.
          const int ahead = yy0 + p.stride_h + (kh - 1) * p.dilation_h;
          if (ahead >= 0 && ahead < h) {
            const int x_lo = std::max(0, xx0), x_hi = std::min(w, xx0 + span);
            for (int ci = 0; ci < cg_in; ++ci) {
              const float* row = src + (static_cast<std::size_t>(ci) * h + ahead) * w;
              for (int x = x_lo; x < x_hi; x += 16) __builtin_prefetch(row + x);
            }
          }
          const float* base;
          const int* offsets;
          if (interior) {
            base = src + static_cast<std::size_t>(yy0) * w + xx0;
            offsets = in_image;
          } else {
            for (int ci = 0; ci < cg_in; ++ci) {
              for (int i = 0; i < kh; ++i) {
                float* row = edge + (static_cast<std::size_t>(ci) * kh + i) * span;
                const int yy = yy0 + i * p.dilation_h;
                if (yy < 0 || yy >= h) {
                  std::fill(row, row + span, 0.0f);
                  continue;
                }
                const float* srow = src + (static_cast<std::size_t>(ci) * h + yy) * w;
                const int lo = std::clamp(-xx0, 0, span), hi = std::clamp(w - xx0, lo, span);
                std::fill(row, row + lo, 0.0f);
                std::memcpy(row + lo, srow + xx0 + lo, sizeof(float) * static_cast<std::size_t>(hi - lo));
                std::fill(row + hi, row + span, 0.0f);
              }
            }
            base = edge;
            offsets = in_edge;
          }
          for (int mp = 0; mp < m_panels; ++mp) {
            const int row0 = mp * kDirectMr, mr = std::min(kDirectMr, cg_out - row0);
            const std::size_t at = static_cast<std::size_t>(row0) * cols + static_cast<std::size_t>(y) * wo + x0;
            const detail::Epilogue e{b, res ? res + at : nullptr, p.relu};
            float* dst = tail ? tile + static_cast<std::size_t>(row0) * kDirectNr : c + at;
            const std::ptrdiff_t ld = tail ? kDirectNr : cols;
            detail::direct_tile(k, a.panel(mp), base, offsets, dst, ld, mr, nr, e, row0);
            if (p.sigmoid) sigmoid_rows(dst, static_cast<std::size_t>(ld), mr, nr);
          }
          if (!tail) continue;
          for (int mp = 0; mp < tail->a->panels(); ++mp) {
            const int row0 = mp * kDirectMr, mr = std::min(kDirectMr, tail->channels - row0);
            const std::size_t at = (static_cast<std::size_t>(n) * tail->channels + row0) * cols +
                                   static_cast<std::size_t>(y) * wo + x0;
            const detail::Epilogue e{tail->bias.empty() ? nullptr : tail->bias.data(), nullptr, tail->relu};
            detail::direct_tile(cg_out, tail->a->panel(mp), tile, in_tile, out.data + at, cols, mr, nr, e, row0);
            if (tail->sigmoid) sigmoid_rows(out.data + at, static_cast<std::size_t>(cols), mr, nr);
          }
        }
      });
    }
  }
}

}  // namespace hoplan::kernels::detail
