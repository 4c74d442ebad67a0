#include "kernels/conv2d.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>

#include "kernels/activation.h"
#include "kernels/detail/gemm.h"
#include "kernels/detail/packed_gemm.h"
#include "kernels/detail/simd.h"
#include "kernels/detail/parallel.h"

namespace hoplan::kernels {
namespace {

std::string dims(const std::array<int, 4>& s) {
  return "[" + std::to_string(s[0]) + ", " + std::to_string(s[1]) + ", " + std::to_string(s[2]) + ", " +
         std::to_string(s[3]) + "]";
}

constexpr int kMinRowsPerThread = 16;  // output channels worth a thread of their own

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

// The sigmoid of the heads, on rows just stored (still in cache): rows x n floats, ld apart.
void sigmoid_rows(float* c, std::size_t ld, int rows, int n) {
  for (int r = 0; r < rows; ++r) {
    const std::span<float> row(c + static_cast<std::size_t>(r) * ld, static_cast<std::size_t>(n));
    sigmoid_cpu(row, row);
  }
}

void check_all(ConstTensorViewF in, ConstTensorViewF weight, std::span<const float> bias,
               const ConstTensorViewF* residual, const Conv2dParams& p, TensorViewF out) {
  const auto want = conv2d_output_shape(in.shape, weight.shape, p);
  if (out.shape != want) throw std::invalid_argument("conv2d: out is " + dims(out.shape) + ", expected " + dims(want));
  if (!bias.empty() && static_cast<int>(bias.size()) != weight.n()) {
    throw std::invalid_argument("conv2d: bias has " + std::to_string(bias.size()) + " values for " +
                                std::to_string(weight.n()) + " output channels");
  }
  if (residual && residual->shape != want) {
    throw std::invalid_argument("conv2d: residual is " + dims(residual->shape) + ", expected " + dims(want));
  }
}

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

std::array<int, 4> conv2d_output_shape(const std::array<int, 4>& in, const std::array<int, 4>& w, const Conv2dParams& p) {
  auto fail = [&](const std::string& why) -> std::array<int, 4> {
    throw std::invalid_argument("conv2d: " + why + " (input " + dims(in) + ", weight " + dims(w) + ")");
  };
  if (p.relu && p.sigmoid) return fail("relu and sigmoid are both set");
  if (p.groups < 1 || p.stride_h < 1 || p.stride_w < 1 || p.dilation_h < 1 || p.dilation_w < 1 || p.pad_h < 0 ||
      p.pad_w < 0) {
    return fail("groups, strides and dilations must be >= 1 and padding >= 0");
  }
  if (in[1] % p.groups != 0 || w[0] % p.groups != 0) return fail("channels are not divisible by groups " + std::to_string(p.groups));
  if (w[1] != in[1] / p.groups) {
    return fail("weight has " + std::to_string(w[1]) + " input channels per group, input gives " +
                std::to_string(in[1] / p.groups));
  }
  const int ho = (in[2] + 2 * p.pad_h - p.dilation_h * (w[2] - 1) - 1) / p.stride_h + 1;
  const int wo = (in[3] + 2 * p.pad_w - p.dilation_w * (w[3] - 1) - 1) / p.stride_w + 1;
  if (w[2] < 1 || w[3] < 1 || ho < 1 || wo < 1) return fail("the kernel does not fit the padded input");
  return {in[0], w[0], ho, wo};
}

void conv2d_reference_cpu(ConstTensorViewF in, ConstTensorViewF weight, std::span<const float> bias,
                          const ConstTensorViewF* residual, const Conv2dParams& p, TensorViewF out) {
  check_all(in, weight, bias, residual, p, out);
  const int cg_in = weight.c(), cg_out = weight.n() / p.groups;
  for (int n = 0; n < out.n(); ++n) {
    for (int co = 0; co < out.c(); ++co) {
      const int g = co / cg_out;
      for (int y = 0; y < out.h(); ++y) {
        for (int x = 0; x < out.w(); ++x) {
          double acc = bias.empty() ? 0.0 : bias[static_cast<std::size_t>(co)];
          for (int ci = 0; ci < cg_in; ++ci) {
            for (int i = 0; i < weight.h(); ++i) {
              const int yy = y * p.stride_h - p.pad_h + i * p.dilation_h;
              if (yy < 0 || yy >= in.h()) continue;
              for (int j = 0; j < weight.w(); ++j) {
                const int xx = x * p.stride_w - p.pad_w + j * p.dilation_w;
                if (xx < 0 || xx >= in.w()) continue;
                acc += static_cast<double>(weight.at(co, ci, i, j)) * in.at(n, g * cg_in + ci, yy, xx);
              }
            }
          }
          if (residual) acc += residual->at(n, co, y, x);
          if (p.relu) acc = std::max(acc, 0.0);
          if (p.sigmoid) acc = 1.0 / (1.0 + std::exp(-acc));
          out.at(n, co, y, x) = static_cast<float>(acc);
        }
      }
    }
  }
}

namespace {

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

// Pixel ranges per thread: the pool hands chunks out as threads free up, so a core slowed
// by a neighbour (or a costlier edge) does not hold the others back.
constexpr int kChunksPerThread = 4;

constexpr int kBlockPanels = 8;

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
GroupSlice group_slice(ConstTensorViewF in, TensorViewF out, const ConstTensorViewF* residual,
                       std::span<const float> bias, int n, int g, int cg_in, int cg_out) {
  const std::size_t in_plane = static_cast<std::size_t>(in.h()) * in.w(), out_plane = static_cast<std::size_t>(out.h()) * out.w();
  const std::size_t first = static_cast<std::size_t>(n) * out.c() + static_cast<std::size_t>(g) * cg_out;
  return {in.data + (static_cast<std::size_t>(n) * in.c() + static_cast<std::size_t>(g) * cg_in) * in_plane,
          out.data + first * out_plane, residual ? residual->data + first * out_plane : nullptr,
          bias.empty() ? nullptr : bias.data() + static_cast<std::size_t>(g) * cg_out};
}  // B panels packed per block: 8 x 32 pixels x kc (256 KiB, L2)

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
      parallel_for(chunks, chunks, [&](int t) {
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

constexpr int kMinPackedRows = 8;   // output channels per group worth a 14-row register tile
constexpr int kMaxDirectRows = 32;  // beyond, a packed block serves enough tiles to pay for itself

bool has_direct_form(const std::array<int, 4>& weight, const Conv2dParams& p) {
  const int cg_out = weight[0] / p.groups;
  return p.stride_w == 1 && cg_out >= kMinPackedRows && cg_out <= kMaxDirectRows;
}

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
      parallel_for(chunks, chunks, [&](int t) {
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

void pack_weights_into(ConstTensorViewF weight, const Conv2dParams& p, Conv2dPackedWeights& out) {
  out.shape = weight.shape;
  out.groups = p.groups;
  out.per_group.resize(static_cast<std::size_t>(p.groups));
  out.direct_per_group.resize(has_direct_form(weight.shape, p) ? static_cast<std::size_t>(p.groups) : 0);
  const int cg_out = weight.n() / p.groups, k = weight.c() * weight.h() * weight.w();
  for (int g = 0; g < p.groups; ++g) {
    const float* wg = weight.data + static_cast<std::size_t>(g) * cg_out * k;
    detail::pack_a(wg, cg_out, k, k, out.per_group[static_cast<std::size_t>(g)]);
    if (!out.direct_per_group.empty()) detail::pack_direct_a(wg, cg_out, k, k, out.direct_per_group[static_cast<std::size_t>(g)]);
  }
}

// The direct kernel over one group: threads over (output row, 48-pixel segment) items.
// Interior items read the image in place; items whose taps leave it first copy their
// input rows, zero-padded, into a per-thread edge buffer.
// With `tail`, each item's tile goes to a per-chunk buffer instead of `out`, and the
// tail's 1x1 convolution of it is what is stored (into out, then [N, C2, Ho, Wo]).
struct DirectTail {
  const detail::DirectA* a;
  std::span<const float> bias;
  bool relu, sigmoid;
  int channels;
};

void conv2d_direct(ConstTensorViewF in, const Conv2dPackedWeights& packed, std::span<const float> bias,
                   const ConstTensorViewF* residual, const Conv2dParams& p, TensorViewF out, Conv2dScratch& scratch,
                   int threads, const DirectTail* tail = nullptr) {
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

// The caller's packed weights, checked against the weight and parameters, or the
// weight packed into `scratch`.
const Conv2dPackedWeights& given_or_packed(const Conv2dPackedWeights* given, ConstTensorViewF weight,
                                           const Conv2dParams& p, Conv2dPackedWeights& scratch) {
  if (!given) {
    pack_weights_into(weight, p, scratch);
    return scratch;
  }
  if (given->shape != weight.shape || given->groups != p.groups ||
      given->direct_per_group.empty() == has_direct_form(weight.shape, p)) {
    throw std::invalid_argument("conv2d: packed weights are " + dims(given->shape) + " in " +
                                std::to_string(given->groups) + " groups for other parameters, the weight is " +
                                dims(weight.shape) + " in " + std::to_string(p.groups));
  }
  return *given;
}

}  // namespace

Conv2dPackedWeights conv2d_pack_weights(ConstTensorViewF weight, const Conv2dParams& p) {
  if (p.groups < 1 || weight.n() % p.groups != 0) {
    throw std::invalid_argument("conv2d_pack_weights: " + std::to_string(weight.n()) +
                                " output channels are not divisible by groups " + std::to_string(p.groups));
  }
  Conv2dPackedWeights packed;
  pack_weights_into(weight, p, packed);
  return packed;
}

void conv2d_cpu(ConstTensorViewF in, ConstTensorViewF weight, std::span<const float> bias,
                const ConstTensorViewF* residual, const Conv2dParams& p, TensorViewF out, Conv2dScratch& scratch,
                int threads, const Conv2dPackedWeights* packed) {
  check_all(in, weight, bias, residual, p, out);
  if (threads <= 0) threads = default_threads();
  if (weight.n() / p.groups < kMinPackedRows) {
    conv2d_small_groups(in, weight, bias, residual, p, out, scratch, threads);
    return;
  }
  const bool direct = has_direct_form(weight.shape, p) && out.w() >= detail::kDirectNr;
  packed = &given_or_packed(packed, weight, p, scratch.packed);
  const bool pointwise = weight.h() == 1 && weight.w() == 1 && p.stride_h == 1 && p.stride_w == 1 && p.pad_h == 0 &&
                         p.pad_w == 0;
  if (direct) conv2d_direct(in, *packed, bias, residual, p, out, scratch, threads);
  else if (pointwise) conv2d_pointwise(in, *packed, bias, residual, p, out, scratch, threads);
  else conv2d_phase_grid(in, *packed, bias, residual, p, out, scratch, threads);
}

void conv2d_with_tail_cpu(ConstTensorViewF in, ConstTensorViewF weight, std::span<const float> bias,
                          const Conv2dParams& p, const Conv2dTail& tail, TensorViewF out, Conv2dTailScratch& scratch,
                          int threads, const Conv2dPackedWeights* packed) {
  const std::array<int, 4> mid = conv2d_output_shape(in.shape, weight.shape, p);
  const Conv2dParams tp{1, 1, 0, 0, 1, 1, 1, tail.params.relu, tail.params.sigmoid};
  const std::array<int, 4> want = conv2d_output_shape(mid, tail.weight.shape, tp);
  if (tail.weight.h() != 1 || tail.weight.w() != 1 || out.shape != want) {
    throw std::invalid_argument("conv2d_with_tail: the tail must be 1x1 over " + std::to_string(mid[1]) +
                                " channels and out " + dims(want) + ", got weight " + dims(tail.weight.shape) +
                                " and out " + dims(out.shape));
  }
  if (threads <= 0) threads = default_threads();
  const bool fused = p.groups == 1 && has_direct_form(weight.shape, p) && has_direct_form(tail.weight.shape, tp) &&
                     mid[3] >= detail::kDirectNr;
  if (!fused) {
    scratch.intermediate.resize(static_cast<std::size_t>(mid[0]) * mid[1] * mid[2] * mid[3]);
    const TensorViewF first{scratch.intermediate.data(), mid};
    conv2d_cpu(in, weight, bias, nullptr, p, first, scratch.first, threads, packed);
    conv2d_cpu(first, tail.weight, tail.bias, nullptr, tp, out, scratch.second, threads, tail.packed);
    return;
  }
  check_all(in, weight, bias, nullptr, p, TensorViewF{nullptr, mid});
  check_all(TensorViewF{nullptr, mid}, tail.weight, tail.bias, nullptr, tp, out);
  packed = &given_or_packed(packed, weight, p, scratch.first.packed);
  const Conv2dPackedWeights& tail_packed = given_or_packed(tail.packed, tail.weight, tp, scratch.second.packed);
  const DirectTail dt{&tail_packed.direct_per_group[0], tail.bias, tp.relu, tp.sigmoid, want[1]};
  conv2d_direct(in, *packed, bias, nullptr, p, out, scratch.first, threads, &dt);
}

}  // namespace hoplan::kernels
