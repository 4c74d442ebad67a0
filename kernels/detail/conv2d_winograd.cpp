// conv2d by Winograd's minimal filtering F(m x m, 3x3), m = 2 or 4 (conv2d_algorithms.h).
//
// Each m x m block of output pixels (a tile) of a 3x3 stride-1 convolution is
//   Y = A^T [ sum_c (G g_kc G^T) .* (B^T d_c B) ] A
// with d_c the tile's a x a input patch in channel c (a = m + 2) and g_kc the 3x3 kernel
// (Lavin & Gray, "Fast Algorithms for Convolutional Neural Networks", 2016; interpolation
// points 0, +-1 for m = 2 and 0, +-1, +-2 for m = 4). Per tile and channel pair that is
// a^2 multiplies instead of 9 m^2: 16 / 36 for F(2x2) (2.25x fewer), 36 / 144 for F(4x4)
// (4x). The sum over channels at each of the a^2 patch positions xi is a GEMM, U_xi
// [K x C] (the transformed weights) times V_xi [C x tiles] (the transformed input), on the
// same register tiles as the other algorithms. F(2x2)'s transforms are exact additions;
// F(4x4)'s have small integer and 1/24..1/4 coefficients, worth ~1e-5 of relative error in
// float at 256 channels (the direct sum: a few 1e-7).
#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <mutex>
#include <string_view>

#include "kernels/detail/conv2d_algorithms.h"
#include "kernels/detail/packed_gemm.h"
#include "kernels/detail/parallel.h"
#include "kernels/detail/simd.h"

namespace hoplan::kernels::detail {

namespace {

// The 1-D transforms of F(m, 3), applied to columns then rows. V is float, double or v16.
template <int M>
struct Transforms;

template <>
struct Transforms<2> {
  static constexpr int kA = 4;
  template <typename V>
  static void input(const V* d, V* r) {  // B^T d
    r[0] = d[0] - d[2];
    r[1] = d[1] + d[2];
    r[2] = d[2] - d[1];
    r[3] = d[1] - d[3];
  }
  template <typename V>
  static void output(const V* m, V* y) {  // A^T m
    y[0] = m[0] + m[1] + m[2];
    y[1] = m[1] - m[2] - m[3];
  }
  static void weight(const double* g, double* u) {  // G g
    u[0] = g[0];
    u[1] = 0.5 * (g[0] + g[1] + g[2]);
    u[2] = 0.5 * (g[0] - g[1] + g[2]);
    u[3] = g[2];
  }
};

template <>
struct Transforms<4> {
  static constexpr int kA = 6;
  template <typename V>
  static void input(const V* d, V* r) {
    const V k4 = V{} + 4.0f, k5 = V{} + 5.0f, k2 = V{} + 2.0f;
    r[0] = k4 * d[0] - k5 * d[2] + d[4];
    r[1] = d[3] + d[4] - k4 * (d[1] + d[2]);
    r[2] = d[4] - d[3] + k4 * (d[1] - d[2]);
    r[3] = d[4] - d[2] + k2 * (d[3] - d[1]);
    r[4] = d[4] - d[2] + k2 * (d[1] - d[3]);
    r[5] = k4 * d[1] - k5 * d[3] + d[5];
  }
  template <typename V>
  static void output(const V* m, V* y) {
    const V k2 = V{} + 2.0f, k4 = V{} + 4.0f, k8 = V{} + 8.0f;
    const V p12 = m[1] + m[2], d12 = m[1] - m[2], p34 = m[3] + m[4], d34 = m[3] - m[4];
    y[0] = m[0] + p12 + p34;
    y[1] = d12 + k2 * d34;
    y[2] = p12 + k4 * p34;
    y[3] = d12 + k8 * d34 + m[5];
  }
  static void weight(const double* g, double* u) {
    u[0] = g[0] / 4;
    u[1] = -(g[0] + g[1] + g[2]) / 6;
    u[2] = -(g[0] - g[1] + g[2]) / 6;
    u[3] = g[0] / 24 + g[1] / 12 + g[2] / 6;
    u[4] = g[0] / 24 - g[1] / 12 + g[2] / 6;
    u[5] = g[2];
  }
};

// 16 tiles of one tile row, one channel, from the padded input split by column phase:
// column M t + j of padded row r is ph[r][j % M][t + j / M], so every read is contiguous
// in t. B^T d B goes to v[xi * xi_stride + t], xi = i a + j.
template <int M>
__attribute__((always_inline)) inline void input_tile(const float* const* rows, std::size_t phase, int t, float* v,
                                                      std::size_t xi_stride) {
  using T = Transforms<M>;
  constexpr int A = T::kA;
  v16 d[A][A];
  for (int r = 0; r < A; ++r)
    for (int j = 0; j < A; ++j) d[r][j] = load16(rows[r] + (j % M) * phase + t + j / M);
  v16 q[A][A];  // B^T d, column by column
  for (int j = 0; j < A; ++j) {
    v16 col[A], out[A];
    for (int r = 0; r < A; ++r) col[r] = d[r][j];
    T::input(col, out);
    for (int i = 0; i < A; ++i) q[i][j] = out[i];
  }
  for (int i = 0; i < A; ++i) {  // (B^T d) B, row by row
    v16 out[A];
    T::input(q[i], out);
    for (int j = 0; j < A; ++j) store16(v + (i * A + j) * xi_stride + t, out[j]);
  }
}

// Tiles [0, n) of one tile row, 16 at a time, the last group whole: it reads up to 16
// floats past each phase row's last tile and writes up to 15 slots past the n-th, which
// the caller's buffers allow.
template <int M>
__attribute__((always_inline)) inline void input_tiles(const float* const* rows, std::size_t phase, int n, float* v,
                                                       std::size_t xi_stride) {
  for (int t = 0; t < n; t += kLanes) input_tile<M>(rows, phase, t, v, xi_stride);
}

// Lane shuffles of two 16-float vectors (`__builtin_shufflevector`: GCC 12 and clang).
__attribute__((always_inline)) inline v16 interleave_lo(const v16& a, const v16& b) {  // a0 b0 a1 b1 .. a7 b7
  return __builtin_shufflevector(a, b, 0, 16, 1, 17, 2, 18, 3, 19, 4, 20, 5, 21, 6, 22, 7, 23);
}
__attribute__((always_inline)) inline v16 interleave_hi(const v16& a, const v16& b) {  // a8 b8 .. a15 b15
  return __builtin_shufflevector(a, b, 8, 24, 9, 25, 10, 26, 11, 27, 12, 28, 13, 29, 14, 30, 15, 31);
}
__attribute__((always_inline)) inline v16 evens(const v16& a, const v16& b) {  // a0 a2 .. a14 b0 b2 .. b14
  return __builtin_shufflevector(a, b, 0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
}
__attribute__((always_inline)) inline v16 odds(const v16& a, const v16& b) {  // a1 a3 .. a15 b1 b3 .. b15
  return __builtin_shufflevector(a, b, 1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31);
}

// m values per tile for the output columns M t + b, b < M, of M vectors of 16 tiles,
// interleaved into 16 M consecutive floats.
template <int M>
__attribute__((always_inline)) inline void interleave(const v16* y, float* out);
template <>
__attribute__((always_inline)) inline void interleave<2>(const v16* y, float* out) {
  store16(out, interleave_lo(y[0], y[1]));
  store16(out + kLanes, interleave_hi(y[0], y[1]));
}
template <>
__attribute__((always_inline)) inline void interleave<4>(const v16* y, float* out) {
  // (y0, y2) and (y1, y3) pairwise, then the two: y0 y1 y2 y3 per tile.
  const v16 a0 = interleave_lo(y[0], y[2]), a1 = interleave_hi(y[0], y[2]);
  const v16 b0 = interleave_lo(y[1], y[3]), b1 = interleave_hi(y[1], y[3]);
  store16(out, interleave_lo(a0, b0));
  store16(out + kLanes, interleave_hi(a0, b0));
  store16(out + 2 * kLanes, interleave_lo(a1, b1));
  store16(out + 3 * kLanes, interleave_hi(a1, b1));
}

// Tiles [0, n) of one tile row and output channel into its M output rows (columns M t ..
// M t + M - 1): A^T m A + bias, + the residual rows, ReLU. `cols` columns are stored (the
// right edge may cut the last tile); rows[r] null below the output's last row.
template <int M>
__attribute__((always_inline)) inline void output_tiles(const float* m, std::size_t xi_stride, int n, int cols,
                                                        float bias, const float* const* res, bool relu,
                                                        float* const* rows) {
  using T = Transforms<M>;
  constexpr int A = T::kA;
  const v16 b = v16{} + bias;
  for (int t = 0; t < n; t += kLanes) {
    v16 s[M][A];  // A^T m, column by column
    for (int j = 0; j < A; ++j) {
      v16 col[A], out[M];
      for (int i = 0; i < A; ++i) col[i] = load16(m + (i * A + j) * xi_stride + t);
      T::output(col, out);
      for (int r = 0; r < M; ++r) s[r][j] = out[r];
    }
    const bool whole = t + kLanes <= n && M * (t + kLanes) <= cols;
    for (int r = 0; r < M && rows[r]; ++r) {
      v16 y[M];
      T::output(s[r], y);
      for (int c = 0; c < M; ++c) y[c] += b;
      float line[M * kLanes];
      interleave<M>(y, line);
      float* dst = rows[r] + M * t;
      const float* add = res[r] ? res[r] + M * t : nullptr;
      if (whole) {
        for (int q = 0; q < M; ++q) {
          v16 x = load16(line + q * kLanes);
          if (add) x += load16(add + q * kLanes);
          if (relu) x = x > v16{} ? x : v16{};
          store16(dst + q * kLanes, x);
        }
      } else {  // the row's last, partial group
        for (int x = 0; x < cols - M * t; ++x) {
          float z = line[x] + (add ? add[x] : 0.0f);
          dst[x] = relu ? std::max(z, 0.0f) : z;
        }
      }
    }
  }
}

// One padded row split by column phase: ph[k][u] = row[M u + k - pad] for u in [0, half),
// zero outside [0, w) (row null: a padding row, all zeros).
template <int M>
__attribute__((always_inline)) inline void split_row(const float* row, int w, int pad, int half, float* ph,
                                                     std::size_t phase) {
  int u = 0;
  auto scalar = [&](int uu) {
    for (int k = 0; k < M; ++k) {
      const int x = M * uu + k - pad;
      ph[k * phase + uu] = row && x >= 0 && x < w ? row[x] : 0.0f;
    }
  };
  if (!row) {
    for (; u < half; ++u) scalar(u);
    return;
  }
  for (; u < half && M * u - pad < 0; ++u) scalar(u);
  for (; u + kLanes <= half && M * (u + kLanes) - pad <= w; u += kLanes) {
    const float* s = row + M * u - pad;
    if constexpr (M == 2) {
      const v16 a = load16(s), c = load16(s + kLanes);
      store16(ph + u, evens(a, c));
      store16(ph + phase + u, odds(a, c));
    } else {  // even / odd columns of each half, then of those
      const v16 a0 = load16(s), a1 = load16(s + kLanes), a2 = load16(s + 2 * kLanes), a3 = load16(s + 3 * kLanes);
      const v16 e0 = evens(a0, a1), o0 = odds(a0, a1), e1 = evens(a2, a3), o1 = odds(a2, a3);
      store16(ph + u, evens(e0, e1));              // columns 0 mod 4
      store16(ph + 2 * phase + u, odds(e0, e1));   // 2 mod 4
      store16(ph + phase + u, evens(o0, o1));      // 1 mod 4
      store16(ph + 3 * phase + u, odds(o0, o1));   // 3 mod 4
    }
  }
  for (; u < half; ++u) scalar(u);
}

// The transforms per ISA (target_clones needs plain functions, not templates).
#define HOPLAN_WINOGRAD_STAGES(M)                                                                                    \
  HOPLAN_SIMD_CLONES void input_tiles_##M(const float* const* rows, std::size_t phase, int n, float* v,           \
                                          std::size_t xi_stride) {                                                \
    input_tiles<M>(rows, phase, n, v, xi_stride);                                                                   \
  }                                                                                                                 \
  HOPLAN_SIMD_CLONES void output_tiles_##M(const float* m, std::size_t xi_stride, int n, int cols, float bias,    \
                                           const float* const* res, bool relu, float* const* rows) {              \
    output_tiles<M>(m, xi_stride, n, cols, bias, res, relu, rows);                                                  \
  }                                                                                                                 \
  HOPLAN_SIMD_CLONES void split_row_##M(const float* row, int w, int pad, int half, float* ph, std::size_t phase) { \
    split_row<M>(row, w, pad, half, ph, phase);                                                                     \
  }
HOPLAN_WINOGRAD_STAGES(2)
HOPLAN_WINOGRAD_STAGES(4)
#undef HOPLAN_WINOGRAD_STAGES

template <int M>
struct Stages {
  static constexpr auto input = M == 2 ? input_tiles_2 : input_tiles_4;
  static constexpr auto output = M == 2 ? output_tiles_2 : output_tiles_4;
  static constexpr auto split = M == 2 ? split_row_2 : split_row_4;
};

std::atomic<bool>& winograd_switch() {
  static std::atomic<bool> on{[] {
    const char* env = std::getenv("HOPLAN_CONV_WINOGRAD");  // "0": off, for comparisons
    return !(env && std::string_view(env) == "0");
  }()};
  return on;
}

int block_for(int out_channels) { return out_channels <= kMaxDirectRows ? kDirectNr : kNr; }

// Multiplies per output pixel and channel pair in the register tiles' slots, padding
// included: (a / m)^2 over the share of slots that hold a tile, times the share of the
// tiles' pixels inside the output.
double slot_cost(int m, int ho, int wo, int out_channels) {
  const int th = (ho + m - 1) / m, tw = (wo + m - 1) / m, tiles = th * tw;
  const int nb = block_for(out_channels), jobs = (tiles + nb - 1) / nb;
  const double fill = static_cast<double>(tiles) / (static_cast<double>(jobs) * nb);
  const double inside = static_cast<double>(ho) * wo / (static_cast<double>(tiles) * m * m);
  return (m + 2.0) * (m + 2.0) / (m * m) / (fill * inside);
}

template <int M>
void pack_form(ConstTensorViewF weight, WinogradForm& form) {
  using T = Transforms<M>;
  constexpr int A = T::kA;
  const int k = weight.n(), c = weight.c();
  std::vector<float> u(static_cast<std::size_t>(A * A) * k * c);  // U_xi [K x C] for each xi
  const std::size_t xi_stride = static_cast<std::size_t>(k) * c;
  for (int o = 0; o < k; ++o) {
    for (int i = 0; i < c; ++i) {
      const float* g = weight.data + (static_cast<std::size_t>(o) * c + i) * 9;
      double gg[A][3];  // G g, column by column
      for (int j = 0; j < 3; ++j) {
        const double col[3] = {g[j], g[3 + j], g[6 + j]};
        double out[A];
        T::weight(col, out);
        for (int r = 0; r < A; ++r) gg[r][j] = out[r];
      }
      for (int r = 0; r < A; ++r) {  // (G g) G^T
        double out[A];
        T::weight(gg[r], out);
        for (int s = 0; s < A; ++s) {
          u[static_cast<std::size_t>(r * A + s) * xi_stride + static_cast<std::size_t>(o) * c + i] = static_cast<float>(out[s]);
        }
      }
    }
  }
  const bool direct = block_for(k) == kDirectNr;
  form.packed.assign(direct ? 0 : A * A, PackedA{});
  form.direct.assign(direct ? A * A : 0, DirectA{});
  for (int xi = 0; xi < A * A; ++xi) {
    const float* uxi = u.data() + static_cast<std::size_t>(xi) * xi_stride;
    if (direct) pack_direct_a(uxi, k, c, c, form.direct[static_cast<std::size_t>(xi)]);
    else pack_a(uxi, k, c, c, form.packed[static_cast<std::size_t>(xi)]);
  }
}

// The layer in blocks of nb tiles (raster order over the tile grid, across tile rows),
// handed to threads as they free up; per block: the input transform of every channel
// into the thread's V [a^2][C][nb], a^2 GEMMs into its M [a^2][K][nb], the output
// transform into `out`. The input is first copied zero-padded, each row split into its M
// column phases: padded rows M ty .. M ty + a - 1 and columns M tx .. M tx + a - 1 are
// tile (ty, tx)'s patch, so the transform has no bounds to check.
template <int M>
void run(ConstTensorViewF in, const WinogradForm& form, std::span<const float> bias, const ConstTensorViewF* residual,
         const Conv2dParams& p, TensorViewF out, Conv2dScratch& scratch, int threads) {
  constexpr int A = Transforms<M>::kA, kXi = A * A;
  const int cin = in.c(), cout = out.c(), h = in.h(), w = in.w(), ho = out.h(), wo = out.w();
  const int th = (ho + M - 1) / M, tw = (wo + M - 1) / M, tiles = th * tw;
  const int nb = block_for(cout);
  const bool direct = nb == kDirectNr;
  const int jobs = (tiles + nb - 1) / nb;
  const int workers = std::max(1, std::min(threads, jobs));
  const int half = tw + 1;  // padded columns of one phase per row
  const std::size_t prow = static_cast<std::size_t>(M) * half, plane = static_cast<std::size_t>(M * th + 2) * prow;
  // Slack: input_tiles and output_tiles read (and the first writes) up to 16 floats past
  // a row; V's matrices are 16 floats apart for the same reason.
  scratch.phases.resize(static_cast<std::size_t>(cin) * plane + 2 * kLanes);
  const std::size_t v_stride = static_cast<std::size_t>(cin) * nb + kLanes;
  const std::size_t v_floats = kXi * v_stride, m_floats = static_cast<std::size_t>(kXi) * cout * nb + kLanes;
  scratch.grid.resize((v_floats + m_floats) * static_cast<std::size_t>(workers));
  scratch.offsets.resize(static_cast<std::size_t>(cin));
  for (int c = 0; c < cin; ++c) scratch.offsets[static_cast<std::size_t>(c)] = c * nb;
  const int m_panels = direct ? (cout + kDirectMr - 1) / kDirectMr : (cout + kMr - 1) / kMr;
  const std::size_t out_plane = static_cast<std::size_t>(ho) * wo;
  for (int n = 0; n < in.n(); ++n) {
    const GroupSlice slice = group_slice(in, out, residual, bias, n, 0, cin, cout);
    const float* src = slice.src;
    float* padded = scratch.phases.data();
    parallel_for(cin, threads, [&](int c) {
      const float* image = src + static_cast<std::size_t>(c) * h * w;
      for (int r = 0; r < M * th + 2; ++r) {
        const int yy = r - p.pad_h;
        Stages<M>::split(yy >= 0 && yy < h ? image + static_cast<std::size_t>(yy) * w : nullptr, w, p.pad_w, half,
                     padded + c * plane + r * prow, static_cast<std::size_t>(half));
      }
    });
    std::atomic<int> next{0};
    parallel_for(workers, workers, [&](int worker) {
      float* v = scratch.grid.data() + (v_floats + m_floats) * static_cast<std::size_t>(worker);
      float* m = v + v_floats;
      for (int job; (job = next.fetch_add(1, std::memory_order_relaxed)) < jobs;) {
        const int t0 = job * nb, count = std::min(nb, tiles - t0);
        // 1. V = B^T d B, tile row by tile row.
        for (int c = 0; c < cin; ++c) {
          for (int t = t0; t < t0 + count;) {
            const int ty = t / tw, tx = t % tw, len = std::min(tw - tx, t0 + count - t);
            const float* rows[A];
            for (int r = 0; r < A; ++r) rows[r] = padded + c * plane + static_cast<std::size_t>(M * ty + r) * prow + tx;
            Stages<M>::input(rows, static_cast<std::size_t>(half), len, v + static_cast<std::size_t>(c) * nb + (t - t0),
                           v_stride);
            t += len;
          }
        }
        // 2. M_xi = U_xi V_xi.
        for (int xi = 0; xi < kXi; ++xi) {
          const float* vxi = v + xi * v_stride;
          float* mxi = m + static_cast<std::size_t>(xi) * cout * nb;
          for (int mp = 0; mp < m_panels; ++mp) {
            if (direct) {
              const int row0 = mp * kDirectMr;
              direct_tile(cin, form.direct[static_cast<std::size_t>(xi)].panel(mp), vxi, scratch.offsets.data(),
                          mxi + static_cast<std::size_t>(row0) * nb, nb, std::min(kDirectMr, cout - row0), count,
                          Epilogue{}, row0);
              continue;
            }
            const PackedA& a = form.packed[static_cast<std::size_t>(xi)];
            const int row0 = mp * kMr;
            for (int blk = 0; blk < a.blocks(); ++blk) {
              const int k0 = a.k_begin[static_cast<std::size_t>(blk)];
              micro_tile(a.k_begin[static_cast<std::size_t>(blk) + 1] - k0, a.panel(blk, mp),
                         vxi + static_cast<std::size_t>(k0) * nb, mxi + static_cast<std::size_t>(row0) * nb, nb,
                         std::min(kMr, cout - row0), count, blk > 0, blk + 1 == a.blocks(), Epilogue{}, row0);
            }
          }
        }
        // 3. Y = A^T M A + bias (+ residual), activation, into the output rows.
        for (int k = 0; k < cout; ++k) {
          const float b = slice.bias ? slice.bias[k] : 0.0f;
          for (int t = t0; t < t0 + count;) {
            const int ty = t / tw, tx = t % tw, len = std::min(tw - tx, t0 + count - t);
            const int cols = std::min(M * len, wo - M * tx);
            float* rows[M];
            const float* res[M];
            int nrows = 0;
            for (int r = 0; r < M; ++r) {
              const bool inside = M * ty + r < ho;
              const std::size_t at = static_cast<std::size_t>(k) * out_plane + static_cast<std::size_t>(M * ty + r) * wo + M * tx;
              rows[r] = inside ? slice.out + at : nullptr;
              res[r] = inside && slice.residual ? slice.residual + at : nullptr;
              nrows += inside;
            }
            Stages<M>::output(m + static_cast<std::size_t>(k) * nb + (t - t0), static_cast<std::size_t>(cout) * nb, len,
                            cols, b, res, p.relu, rows);
            if (p.sigmoid) {
              for (int r = 0; r < nrows; ++r) sigmoid_rows(rows[r], 0, 1, cols);
            }
            t += len;
          }
        }
      }
    });
  }
}

}  // namespace

void allow_winograd(bool on) { winograd_switch().store(on); }
bool winograd_allowed() { return winograd_switch().load(std::memory_order_relaxed); }

bool has_winograd_form(const std::array<int, 4>& weight, const Conv2dParams& p) {
  return p.groups == 1 && weight[2] == 3 && weight[3] == 3 && p.stride_h == 1 && p.stride_w == 1 &&
         p.dilation_h == 1 && p.dilation_w == 1 && weight[0] >= kMinPackedRows && weight[1] >= kMinWinogradDepth;
}

int winograd_tile(int ho, int wo, int out_channels) {
  // The direct sum costs 9 per pixel and channel pair; Winograd's transforms are paid for
  // only when its slots cost at most 0.6 of that (measured: 14 x 14 at F(2x2), cost 5.2,
  // is 1.2x faster than the direct kernel; 7 x 7, cost 10.4, would be slower).
  const double c2 = slot_cost(2, ho, wo, out_channels), c4 = slot_cost(4, ho, wo, out_channels);
  const double best = std::min(c2, c4);
  if (best > kMaxWinogradCost) return 0;
  return c4 <= c2 ? 4 : 2;
}

const WinogradForm& winograd_form(const Conv2dPackedWeights& packed, ConstTensorViewF weight, int m) {
  WinogradForms& forms = *packed.winograd;
  const int which = m == 4 ? 1 : 0;
  WinogradForm& form = forms.form[which];
  if (!form.ready.load(std::memory_order_acquire)) {
    const std::lock_guard lock(forms.mutex);
    if (!form.ready.load(std::memory_order_relaxed)) {
      if (m == 4) pack_form<4>(weight, form);
      else pack_form<2>(weight, form);
      form.ready.store(true, std::memory_order_release);
    }
  }
  return form;
}

void conv2d_winograd(ConstTensorViewF in, ConstTensorViewF weight, const Conv2dPackedWeights& packed,
                     std::span<const float> bias, const ConstTensorViewF* residual, const Conv2dParams& p,
                     TensorViewF out, Conv2dScratch& scratch, int threads, int m) {
  const WinogradForm& form = winograd_form(packed, weight, m);
  if (m == 4) run<4>(in, form, bias, residual, p, out, scratch, threads);
  else run<2>(in, form, bias, residual, p, out, scratch, threads);
}

}  // namespace hoplan::kernels::detail
