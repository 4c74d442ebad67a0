// conv2d, the direct kernel (conv2d_algorithms.h).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>

#include "kernels/detail/conv2d_algorithms.h"
#include "kernels/detail/gemm.h"
#include "kernels/detail/packed_gemm.h"
#include "kernels/detail/parallel.h"
#include "kernels/detail/simd.h"
#include "kernels/upsample2x.h"

namespace hoplan::kernels::detail {

namespace {

int ring_slot(int row, int ring) { return ((row % ring) + ring) % ring; }

// Rows [yy0, yy0 + ring) of upsample2x(src) (zero outside the image, zero-padded by pad_w
// on both sides) into their ring slots, those already there kept.
void load_window(const float* src, int h_in, int w_in, int channels, int yy0, int ring, int pad_w, int row_len,
                 int* held, float* window) {
  const int h = 2 * h_in, w = 2 * w_in;
  float* across = window + static_cast<std::size_t>(channels) * ring * row_len;
  for (int yy = yy0; yy < yy0 + ring; ++yy) {
    const int slot = ring_slot(yy, ring);
    if (held[slot] == yy) continue;
    held[slot] = yy;
    for (int ci = 0; ci < channels; ++ci) {
      float* row = window + (static_cast<std::size_t>(ci) * ring + slot) * row_len;
      if (yy < 0 || yy >= h) {
        std::fill(row, row + row_len, 0.0f);
        continue;
      }
      // Only the padding is cleared: the slack past it feeds only the columns a partial
      // tile drops, and holds finite values from an earlier row or zeros.
      for (int x = 0; x < pad_w; ++x) row[x] = row[pad_w + w + x] = 0.0f;
      upsample2x_bilinear_row(src + static_cast<std::size_t>(ci) * h_in * w_in, h_in, w_in, yy, across, row + pad_w);
    }
  }
}

// The window offsets of every tap (plane ci, kernel row i, column j) for the output row
// whose taps start at input row yy0: its rows' ring slots, then the column.
__attribute__((always_inline)) inline void window_taps(int channels, int kh, int kw, int dilation_h, int dilation_w, int yy0, int ring, int row_len, int* offsets) {
  for (int ci = 0, tap = 0; ci < channels; ++ci) {
    for (int i = 0; i < kh; ++i) {
      const int slot = ring_slot(yy0 + i * dilation_h, ring);
      for (int j = 0; j < kw; ++j, ++tap) offsets[tap] = (ci * ring + slot) * row_len + j * dilation_w;
    }
  }
}

// Input row `row` of every plane, columns [xx0, xx0 + span) clipped to the image, asked
// for ahead of use: it is the one row the next output row adds, and 32+ rows a plane
// apart are more streams than the hardware prefetcher follows.
__attribute__((always_inline)) inline void prefetch_row(const float* src, int channels, int h, int w, int row, int xx0, int span) {
  if (row < 0 || row >= h) return;
  const int x_lo = std::max(0, xx0), x_hi = std::min(w, xx0 + span);
  for (int ci = 0; ci < channels; ++ci) {
    const float* r = src + (static_cast<std::size_t>(ci) * h + row) * w;
    for (int x = x_lo; x < x_hi; x += 16) __builtin_prefetch(r + x);
  }
}

// An item whose taps leave the image: its kh input rows of every plane, columns
// [xx0, xx0 + span), into `edge`, zero outside the image.
__attribute__((always_inline)) inline void copy_edge_rows(const float* src, int channels, int h, int w, int kh, int dilation_h, int yy0, int xx0, int span,
                    float* edge) {
  for (int ci = 0; ci < channels; ++ci) {
    for (int i = 0; i < kh; ++i) {
      float* row = edge + (static_cast<std::size_t>(ci) * kh + i) * span;
      const int yy = yy0 + i * dilation_h;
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
}

// The tail's 1x1 convolution of an item's tile, stored into out.
void store_tail(const DirectTail& tail, const float* tile, const int* in_tile, int cg_out, TensorViewF out, int n, int cols,
                int y, int wo, int x0, int nr) {
  for (int mp = 0; mp < tail.a->panels(); ++mp) {
    const int row0 = mp * kDirectMr, mr = std::min(kDirectMr, tail.channels - row0);
    const std::size_t at = (static_cast<std::size_t>(n) * tail.channels + row0) * cols + static_cast<std::size_t>(y) * wo + x0;
    const Epilogue e{tail.bias.empty() ? nullptr : tail.bias.data(), nullptr, tail.relu};
    direct_tile(cg_out, tail.a->panel(mp), tile, in_tile, out.data + at, cols, mr, nr, e, row0);
    if (tail.sigmoid) sigmoid_rows(out.data + at, static_cast<std::size_t>(cols), mr, nr);
  }
}

}  // namespace

// The direct kernel over one group: threads over (output row, 48-pixel segment) items.
// Interior items read the image in place; items whose taps leave it first copy their
// input rows, zero-padded, into a per-thread edge buffer.
// With `tail`, each item's tile goes to a per-chunk buffer instead of `out`, and the
// tail's 1x1 convolution of it is what is stored (into out, then [N, C2, Ho, Wo]).
// With `upsampled_input`, the convolution's input is upsample2x(in, bilinear), made a row
// at a time: each chunk keeps the input rows its current output row reads, zero-padded,
// in a ring of window rows (each upsampled row is made once per chunk, and the 4x larger
// image is never written to memory).
void conv2d_direct(ConstTensorViewF in, const Conv2dPackedWeights& packed, std::span<const float> bias,
                   const ConstTensorViewF* residual, const Conv2dParams& p, TensorViewF out, Conv2dScratch& scratch,
                   int threads, const DirectTail* tail, bool upsampled_input) {
  using detail::kDirectMr;
  using detail::kDirectNr;
  const int kh = packed.shape[2], kw = packed.shape[3];
  const int cg_in = packed.shape[1], cg_out = packed.shape[0] / p.groups;
  const int up = upsampled_input ? 2 : 1;
  const int h = up * in.h(), w = up * in.w(), ho = out.h(), wo = out.w(), cols = ho * wo;
  const int k = cg_in * kh * kw;
  const int span = kDirectNr + (kw - 1) * p.dilation_w;  // input columns one item reads per tap row
  const int segments = (wo + kDirectNr - 1) / kDirectNr;
  const int items = ho * segments;
  const int chunks = std::max(1, std::min(kChunksPerThread * threads, items));
  // The upsampled input's window: `ring` rows a plane (the rows one output row's taps
  // span), each the padded row plus kDirectNr columns of slack (a tile reads kDirectNr
  // floats whatever its width), then 4 w_in floats for upsample2x_bilinear_row.
  const int ring = (kh - 1) * p.dilation_h + 1;
  const int row_len = w + 2 * p.pad_w + kDirectNr;
  const std::size_t window_floats = upsampled_input ? static_cast<std::size_t>(cg_in) * ring * row_len + 4 * static_cast<std::size_t>(in.w()) : 0;
  const std::size_t edge_floats = std::max(static_cast<std::size_t>(cg_in) * kh * span, window_floats);
  const std::size_t tile_floats = tail ? static_cast<std::size_t>(cg_out) * kDirectNr : 0;
  const std::size_t chunk_floats = edge_floats + tile_floats;
  if (scratch.panels.size() < chunk_floats * static_cast<std::size_t>(chunks)) scratch.panels.resize(chunk_floats * chunks);
  // Tap offsets: in the image (plane ci, row i dh, column j dw), in the edge rows, and
  // the tail's (channel c of the tile buffer).
  scratch.offsets.resize(2 * static_cast<std::size_t>(k) + static_cast<std::size_t>(cg_out) +
                         (upsampled_input ? static_cast<std::size_t>(k) * chunks : 0));
  int* in_image = scratch.offsets.data();
  int* in_edge = in_image + k;
  int* in_tile = in_edge + k;
  int* in_window = in_tile + cg_out;  // per chunk: the current output row's taps in its window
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
      parallel_chunks(chunks, threads, [&](int t) {
        float* edge = scratch.panels.data() + chunk_floats * static_cast<std::size_t>(t);
        float* tile = edge + edge_floats;
        const int i0 = static_cast<int>(static_cast<long>(items) * t / chunks);
        const int i1 = static_cast<int>(static_cast<long>(items) * (t + 1) / chunks);
        int* window_offsets = in_window + static_cast<std::size_t>(k) * t;
        std::array<int, kMaxWindowRing> held;  // the input row in each window slot
        held.fill(std::numeric_limits<int>::min());
        int window_y = -1;
        for (int item = i0; item < i1; ++item) {
          const int y = item / segments, x0 = (item % segments) * kDirectNr;
          const int nr = std::min(kDirectNr, wo - x0);
          const int yy0 = y * p.stride_h - p.pad_h, xx0 = x0 - p.pad_w;
          const float* base;
          const int* offsets;
          if (upsampled_input) {
            if (y != window_y) {
              load_window(src, in.h(), in.w(), cg_in, yy0, ring, p.pad_w, row_len, held.data(), edge);
              window_taps(cg_in, kh, kw, p.dilation_h, p.dilation_w, yy0, ring, row_len, window_offsets);
              window_y = y;
            }
            base = edge + x0;  // padded column x0 is input column xx0
            offsets = window_offsets;
          } else {
            prefetch_row(src, cg_in, h, w, yy0 + p.stride_h + (kh - 1) * p.dilation_h, xx0, span);
            if (yy0 >= 0 && yy0 + (kh - 1) * p.dilation_h < h && xx0 >= 0 && xx0 + span <= w) {  // interior
              base = src + static_cast<std::size_t>(yy0) * w + xx0;
              offsets = in_image;
            } else {
              copy_edge_rows(src, cg_in, h, w, kh, p.dilation_h, yy0, xx0, span, edge);
              base = edge;
              offsets = in_edge;
            }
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
          if (tail) store_tail(*tail, tile, in_tile, cg_out, out, n, cols, y, wo, x0, nr);
        }
      });
    }
  }
}

}  // namespace hoplan::kernels::detail
