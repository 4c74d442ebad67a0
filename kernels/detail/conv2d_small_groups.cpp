// conv2d for groups of fewer than 8 output channels (conv2d_algorithms.h).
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

// bias + residual + relu over one output plane (or block of it).
void epilogue(float* o, std::size_t n, float b, const float* res, bool relu) {
  if (res) {
    for (std::size_t i = 0; i < n; ++i) o[i] += b + res[i];
  } else if (b != 0.0f) {
    for (std::size_t i = 0; i < n; ++i) o[i] += b;
  }
  if (relu) {
    for (std::size_t i = 0; i < n; ++i) o[i] = std::max(o[i], 0.0f);
  }
}

}  // namespace

// im2col + small-tile GEMM, threads over groups when there are many: for groups with few
// output channels, where a 14-row register tile would mostly compute zeros.
void conv2d_small_groups(ConstTensorViewF in, ConstTensorViewF weight, std::span<const float> bias,
                         const ConstTensorViewF* residual, const Conv2dParams& p, TensorViewF out,
                         Conv2dScratch& scratch, int threads) {
  const int kh = weight.h(), kw = weight.w();
  const int cg_in = weight.c(), cg_out = weight.n() / p.groups;
  const int h = in.h(), w = in.w(), ho = out.h(), wo = out.w();
  const int k = cg_in * kh * kw;
  const int cols = ho * wo;
  const bool pointwise = kh == 1 && kw == 1 && p.stride_h == 1 && p.stride_w == 1 && p.pad_h == 0 && p.pad_w == 0;

  // im2col of group g of image n for output columns [c0, c1): row (ci, i, j), column
  // y * wo + x. Disjoint column ranges may be filled concurrently.
  auto im2col = [&](const float* src, int c0, int c1, float* col) {
    for (int ci = 0; ci < cg_in; ++ci) {
      const float* plane = src + static_cast<std::size_t>(ci) * h * w;
      for (int i = 0; i < kh; ++i) {
        for (int j = 0; j < kw; ++j) {
          float* row = col + (static_cast<std::size_t>(ci) * kh * kw + i * kw + j) * cols;
          for (int q = c0; q < c1; ++q) {
            const int y = q / wo, x = q % wo;
            const int yy = y * p.stride_h - p.pad_h + i * p.dilation_h;
            const int xx = x * p.stride_w - p.pad_w + j * p.dilation_w;
            row[q] = (yy >= 0 && yy < h && xx >= 0 && xx < w) ? plane[static_cast<std::size_t>(yy) * w + xx] : 0.0f;
          }
        }
      }
    }
  };
  auto source = [&](int n, int g) {
    return in.data + (static_cast<std::size_t>(n) * in.c() + static_cast<std::size_t>(g) * cg_in) * h * w;
  };
  // Output channels [m0, m1) x columns [c0, c1) of group g: GEMM, then the epilogue.
  auto block = [&](int n, int g, const float* colmat, int m0, int m1, int c0, int c1) {
    float* dst = out.data + (static_cast<std::size_t>(n) * out.c() + static_cast<std::size_t>(g) * cg_out) * cols;
    const float* wg = weight.data + (static_cast<std::size_t>(g) * cg_out + m0) * k;
    gemm(m1 - m0, c1 - c0, k, wg, k, colmat + c0, cols, dst + static_cast<std::size_t>(m0) * cols + c0, cols);
    for (int co = m0; co < m1; ++co) {
      const int oc = g * cg_out + co;
      const float b = bias.empty() ? 0.0f : bias[static_cast<std::size_t>(oc)];
      const float* res = residual ? residual->data + (static_cast<std::size_t>(n) * out.c() + oc) * cols + c0 : nullptr;
      epilogue(dst + static_cast<std::size_t>(co) * cols + c0, static_cast<std::size_t>(c1 - c0), b, res, p.relu);
      if (p.sigmoid) sigmoid_rows(dst + static_cast<std::size_t>(co) * cols + c0, 0, 1, c1 - c0);
    }
  };

  const std::size_t col_size = pointwise ? 0 : static_cast<std::size_t>(k) * cols;
  if (p.groups >= threads && threads > 1) {
    // Many groups (depthwise and the like): threads over groups, a buffer each.
    scratch.columns.resize(col_size * static_cast<std::size_t>(threads));
    for (int n = 0; n < in.n(); ++n) {
      parallel_for(threads, threads, [&](int t) {
        float* col = scratch.columns.data() + col_size * static_cast<std::size_t>(t);
        const int g0 = static_cast<int>(static_cast<long>(p.groups) * t / threads);
        const int g1 = static_cast<int>(static_cast<long>(p.groups) * (t + 1) / threads);
        for (int g = g0; g < g1; ++g) {
          if (!pointwise) im2col(source(n, g), 0, cols, col);
          block(n, g, pointwise ? source(n, g) : col, 0, cg_out, 0, cols);
        }
      });
    }
    return;
  }
  // Few groups: threads over output columns when there are many, else over output
  // channels (the small late layers); im2col first, split by columns.
  scratch.columns.resize(col_size);
  const bool by_columns = cols >= 64 * threads || cg_out < 2 * kMinRowsPerThread;
  for (int n = 0; n < in.n(); ++n) {
    for (int g = 0; g < p.groups; ++g) {
      const float* colmat = pointwise ? source(n, g) : scratch.columns.data();
      const int col_chunks = std::max(1, std::min(threads, (cols + 63) / 64));
      if (!pointwise) {
        parallel_for(col_chunks, col_chunks, [&](int c) {
          im2col(source(n, g), static_cast<int>(static_cast<long>(cols) * c / col_chunks),
                 static_cast<int>(static_cast<long>(cols) * (c + 1) / col_chunks), scratch.columns.data());
        });
      }
      if (by_columns) {
        parallel_for(col_chunks, col_chunks, [&](int c) {
          const int c0 = static_cast<int>(static_cast<long>(cols) * c / col_chunks);
          const int c1 = static_cast<int>(static_cast<long>(cols) * (c + 1) / col_chunks);
          if (c1 > c0) block(n, g, colmat, 0, cg_out, c0, c1);
        });
      } else {
        const int row_chunks = std::max(1, std::min(threads, cg_out / kMinRowsPerThread));
        parallel_for(row_chunks, row_chunks, [&](int c) {
          const int m0 = static_cast<int>(static_cast<long>(cg_out) * c / row_chunks);
          const int m1 = static_cast<int>(static_cast<long>(cg_out) * (c + 1) / row_chunks);
          if (m1 > m0) block(n, g, colmat, m0, m1, 0, cols);
        });
      }
    }
  }
}

}  // namespace hoplan::kernels::detail
