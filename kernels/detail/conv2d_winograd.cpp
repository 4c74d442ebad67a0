// conv2d by Winograd's minimal filtering F(2x2, 3x3) (conv2d_algorithms.h).
//
// Each 2x2 block of output pixels (a tile) of a 3x3 stride-1 convolution is
//   Y = A^T [ sum_c (G g_kc G^T) .* (B^T d_c B) ] A
// with d_c the tile's 4x4 input patch in channel c and g_kc the 3x3 kernel: per tile and
// channel pair 16 multiplies instead of 36. The sum over channels at each of the 16 patch
// positions xi is a GEMM, U_xi [K x C] (the transformed weights, packed at load) times
// V_xi [C x tiles] (the transformed input), on the same register tiles as the other
// algorithms. The transforms are additions only (B, A hold 0 and +-1; G's halves are in U),
// so the result differs from the direct sum by a few roundings, not by a method error.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <string_view>

#include "kernels/detail/conv2d_algorithms.h"
#include "kernels/detail/packed_gemm.h"
#include "kernels/detail/parallel.h"
#include "kernels/detail/simd.h"

namespace hoplan::kernels::detail {

namespace {

constexpr int kXi = 16;  // positions of a 4x4 patch

// Tiles [0, n) of one tile row, one channel: tile t's patch is padded rows r = 0..3 at
// columns 2t..2t+3, that is e[r][t], o[r][t], e[r][t + 1], o[r][t + 1] (the even and odd
// columns of each row stored apart, so every read is contiguous in t). B^T d B goes to
// v[xi * xi_stride + t]. V is float (one tile) or v16 (16 tiles), read by `load` and
// written by `store`.
template <typename V, typename L, typename S>
__attribute__((always_inline)) inline void input_tile(const float* const* e, const float* const* o, int t, float* v,
                                                      std::size_t xi_stride, L load, S store) {
  V d[4][4];
  for (int r = 0; r < 4; ++r) {
    d[r][0] = load(e[r] + t);
    d[r][1] = load(o[r] + t);
    d[r][2] = load(e[r] + t + 1);
    d[r][3] = load(o[r] + t + 1);
  }
  V q[4][4];  // B^T d
  for (int j = 0; j < 4; ++j) {
    q[0][j] = d[0][j] - d[2][j];
    q[1][j] = d[1][j] + d[2][j];
    q[2][j] = d[2][j] - d[1][j];
    q[3][j] = d[1][j] - d[3][j];
  }
  for (int i = 0; i < 4; ++i) {  // (B^T d) B
    store(v + (4 * i + 0) * xi_stride + t, q[i][0] - q[i][2]);
    store(v + (4 * i + 1) * xi_stride + t, q[i][1] + q[i][2]);
    store(v + (4 * i + 2) * xi_stride + t, q[i][2] - q[i][1]);
    store(v + (4 * i + 3) * xi_stride + t, q[i][1] - q[i][3]);
  }
}

// 16 tiles at a time, the last group whole: it reads up to 16 floats past each row's
// last tile and writes up to 15 slots past the n-th, which the caller's buffers allow.
HOPLAN_SIMD_CLONES
void input_tiles(const float* const* e, const float* const* o, int n, float* v, std::size_t xi_stride) {
  for (int t = 0; t < n; t += kLanes) input_tile<v16>(e, o, t, v, xi_stride, load16, store16);
}

// A^T m A for tile t of one output channel, m[xi * xi_stride + t]: the tile's 2x2 pixels
// (top left, top right, bottom left, bottom right) in y.
template <typename V, typename L>
__attribute__((always_inline)) inline void output_tile(const float* m, std::size_t xi_stride, int t, L load, V y[4]) {
  V s[2][4];  // A^T m
  for (int j = 0; j < 4; ++j) {
    const V m0 = load(m + j * xi_stride + t), m1 = load(m + (4 + j) * xi_stride + t);
    const V m2 = load(m + (8 + j) * xi_stride + t), m3 = load(m + (12 + j) * xi_stride + t);
    s[0][j] = m0 + m1 + m2;
    s[1][j] = m1 - m2 - m3;
  }
  y[0] = s[0][0] + s[0][1] + s[0][2];
  y[1] = s[0][1] - s[0][2] - s[0][3];
  y[2] = s[1][0] + s[1][1] + s[1][2];
  y[3] = s[1][1] - s[1][2] - s[1][3];
}

// Tiles [0, n) of one tile row and output channel into its two output rows (columns 2t,
// 2t + 1): + bias, + the residual rows, ReLU. `cols` columns are stored (2n, or 2n - 1 at
// the right edge of an odd width); row1 is null at the bottom of an odd height.
HOPLAN_SIMD_CLONES
void output_tiles(const float* m, std::size_t xi_stride, int n, int cols, float bias, const float* res0,
                  const float* res1, bool relu, float* row0, float* row1) {
  float* rows[2] = {row0, row1};
  const float* res[2] = {res0, res1};
  int t = 0;
  const v16 b = v16{} + bias;
  // 16 tiles -> 32 columns per row, the even and odd columns interleaved.
  for (; t + kLanes <= n && 2 * (t + kLanes) <= cols; t += kLanes) {
    v16 y[4];
    output_tile<v16>(m, xi_stride, t, load16, y);
    for (int r = 0; r < 2 && rows[r]; ++r) {
      const v16 ev = y[2 * r] + b, od = y[2 * r + 1] + b;
      v16 lo = __builtin_shuffle(ev, od, i16{0, 16, 1, 17, 2, 18, 3, 19, 4, 20, 5, 21, 6, 22, 7, 23});
      v16 hi = __builtin_shuffle(ev, od, i16{8, 24, 9, 25, 10, 26, 11, 27, 12, 28, 13, 29, 14, 30, 15, 31});
      if (res[r]) {
        lo += load16(res[r] + 2 * t);
        hi += load16(res[r] + 2 * t + kLanes);
      }
      if (relu) {
        lo = lo > v16{} ? lo : v16{};
        hi = hi > v16{} ? hi : v16{};
      }
      store16(rows[r] + 2 * t, lo);
      store16(rows[r] + 2 * t + kLanes, hi);
    }
  }
  if (t < n) {  // the rest, from 16 tiles (m has room) through a buffer
    v16 y[4];
    output_tile<v16>(m, xi_stride, t, load16, y);
    for (int r = 0; r < 2 && rows[r]; ++r) {
      float ev[kLanes], od[kLanes];
      store16(ev, y[2 * r] + b);
      store16(od, y[2 * r + 1] + b);
      for (int x = 2 * t; x < cols; ++x) {
        float z = (x & 1) ? od[(x >> 1) - t] : ev[(x >> 1) - t];
        if (res[r]) z += res[r][x];
        rows[r][x] = relu ? std::max(z, 0.0f) : z;
      }
    }
  }
}

// One padded row's even and odd columns: even[u] = row[2u - pad], odd[u] = row[2u + 1 -
// pad] for u in [0, half), zero outside [0, w) (row null: a padding row, all zeros).
HOPLAN_SIMD_CLONES
void split_row(const float* row, int w, int pad, int half, float* even, float* odd) {
  int u = 0;
  if (row) {
    auto scalar = [&](int uu) {
      const int x0 = 2 * uu - pad, x1 = x0 + 1;
      even[uu] = x0 >= 0 && x0 < w ? row[x0] : 0.0f;
      odd[uu] = x1 >= 0 && x1 < w ? row[x1] : 0.0f;
    };
    for (; u < half && 2 * u - pad < 0; ++u) scalar(u);
    // 16 columns of each parity from 32 in a row.
    for (; u + kLanes <= half && 2 * (u + kLanes) - pad <= w; u += kLanes) {
      const v16 lo = load16(row + 2 * u - pad), hi = load16(row + 2 * u - pad + kLanes);
      store16(even + u, __builtin_shuffle(lo, hi, i16{0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30}));
      store16(odd + u, __builtin_shuffle(lo, hi, i16{1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31}));
    }
    for (; u < half; ++u) scalar(u);
    return;
  }
  for (; u < half; ++u) even[u] = odd[u] = 0.0f;
}

std::atomic<bool>& winograd_switch() {
  static std::atomic<bool> on{[] {
    const char* env = std::getenv("HOPLAN_CONV_WINOGRAD");  // "0": off, for comparisons
    return !(env && std::string_view(env) == "0");
  }()};
  return on;
}

}  // namespace

void allow_winograd(bool on) { winograd_switch().store(on); }
bool winograd_allowed() { return winograd_switch().load(std::memory_order_relaxed); }

bool has_winograd_form(const std::array<int, 4>& weight, const Conv2dParams& p) {
  return p.groups == 1 && weight[2] == 3 && weight[3] == 3 && p.stride_h == 1 && p.stride_w == 1 &&
         p.dilation_h == 1 && p.dilation_w == 1 && weight[0] >= kMinPackedRows && weight[1] >= kMinWinogradDepth;
}

bool winograd_pays(int ho, int wo, int out_channels) {
  const int tiles = ((ho + 1) / 2) * ((wo + 1) / 2);
  const int nb = winograd_block(out_channels);
  const int jobs = (tiles + nb - 1) / nb;
  // The register tiles' columns a layer fills: below ~3/4 the saved multiplies go to
  // padding, and each block streams all 16 transformed weight matrices.
  return tiles >= kMinWinogradTiles && 4L * tiles >= 3L * jobs * nb;
}

int winograd_block(int out_channels) { return out_channels <= kMaxDirectRows ? kDirectNr : kNr; }

void pack_winograd_weights(const float* w, int k, int c, std::vector<PackedA>& packed, std::vector<DirectA>& direct) {
  // U_xi = (G g G^T)[xi], G = [1 0 0; 1/2 1/2 1/2; 1/2 -1/2 1/2; 0 0 1], in double.
  std::vector<float> u(static_cast<std::size_t>(kXi) * k * c);
  const std::size_t xi_stride = static_cast<std::size_t>(k) * c;
  for (int o = 0; o < k; ++o) {
    for (int i = 0; i < c; ++i) {
      const float* g = w + (static_cast<std::size_t>(o) * c + i) * 9;
      double gg[4][3];  // G g
      for (int j = 0; j < 3; ++j) {
        const double a = g[j], b = g[3 + j], d = g[6 + j];
        gg[0][j] = a;
        gg[1][j] = 0.5 * (a + b + d);
        gg[2][j] = 0.5 * (a - b + d);
        gg[3][j] = d;
      }
      for (int r = 0; r < 4; ++r) {  // (G g) G^T
        const double a = gg[r][0], b = gg[r][1], d = gg[r][2];
        const double row[4] = {a, 0.5 * (a + b + d), 0.5 * (a - b + d), d};
        for (int s = 0; s < 4; ++s) {
          u[static_cast<std::size_t>(4 * r + s) * xi_stride + static_cast<std::size_t>(o) * c + i] =
              static_cast<float>(row[s]);
        }
      }
    }
  }
  const bool use_direct = winograd_block(k) == kDirectNr;
  packed.assign(use_direct ? 0 : kXi, PackedA{});
  direct.assign(use_direct ? kXi : 0, DirectA{});
  for (int xi = 0; xi < kXi; ++xi) {
    const float* uxi = u.data() + static_cast<std::size_t>(xi) * xi_stride;
    if (use_direct) pack_direct_a(uxi, k, c, c, direct[static_cast<std::size_t>(xi)]);
    else pack_a(uxi, k, c, c, packed[static_cast<std::size_t>(xi)]);
  }
}

// The layer in blocks of nb tiles (raster order over the tile grid, across tile rows),
// handed to threads as they free up; per block: the input transform of every channel
// into the thread's V [16][C][nb], 16 GEMMs into its M [16][K][nb], the output
// transform into `out`. The input is first copied zero-padded, each row's even and odd
// columns apart: padded rows 2 ty .. 2 ty + 3 and columns 2 tx .. 2 tx + 3 are tile
// (ty, tx)'s patch, so the transform has no bounds to check.
void conv2d_winograd(ConstTensorViewF in, const Conv2dPackedWeights& packed, std::span<const float> bias,
                     const ConstTensorViewF* residual, const Conv2dParams& p, TensorViewF out, Conv2dScratch& scratch,
                     int threads) {
  const int cin = in.c(), cout = out.c(), h = in.h(), w = in.w(), ho = out.h(), wo = out.w();
  const int th = (ho + 1) / 2, tw = (wo + 1) / 2, tiles = th * tw;
  const int nb = winograd_block(cout);
  const bool direct = nb == kDirectNr;
  const int jobs = (tiles + nb - 1) / nb;
  const int workers = std::max(1, std::min(threads, jobs));
  const int half = tw + 1;  // padded columns of one parity per row
  const std::size_t prow = 2 * static_cast<std::size_t>(half), plane = static_cast<std::size_t>(2 * th + 2) * prow;
  // Slack: input_tiles and output_tiles read (and the first writes) up to 16 floats past
  // a row; V's 16 matrices are 16 floats apart for the same reason.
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
      for (int r = 0; r < 2 * th + 2; ++r) {
        float* even = padded + c * plane + r * prow;
        const int yy = r - p.pad_h;
        split_row(yy >= 0 && yy < h ? image + static_cast<std::size_t>(yy) * w : nullptr, w, p.pad_w, half, even,
                  even + half);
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
            const float* e[4];
            const float* o[4];
            for (int r = 0; r < 4; ++r) {
              e[r] = padded + c * plane + static_cast<std::size_t>(2 * ty + r) * prow + tx;
              o[r] = e[r] + half;
            }
            input_tiles(e, o, len, v + static_cast<std::size_t>(c) * nb + (t - t0), v_stride);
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
              direct_tile(cin, packed.winograd_direct[static_cast<std::size_t>(xi)].panel(mp), vxi,
                          scratch.offsets.data(), mxi + static_cast<std::size_t>(row0) * nb, nb,
                          std::min(kDirectMr, cout - row0), count, Epilogue{}, row0);
              continue;
            }
            const PackedA& a = packed.winograd[static_cast<std::size_t>(xi)];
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
            const int cols = std::min(2 * len, wo - 2 * tx);
            const std::size_t at = static_cast<std::size_t>(k) * out_plane + static_cast<std::size_t>(2 * ty) * wo + 2 * tx;
            const bool second = 2 * ty + 1 < ho;
            const float* res = slice.residual ? slice.residual + at : nullptr;
            float* dst = slice.out + at;
            output_tiles(m + static_cast<std::size_t>(k) * nb + (t - t0), static_cast<std::size_t>(cout) * nb, len, cols,
                         b, res, res && second ? res + wo : nullptr, p.relu, dst, second ? dst + wo : nullptr);
            if (p.sigmoid) sigmoid_rows(dst, static_cast<std::size_t>(wo), second ? 2 : 1, cols);
            t += len;
          }
        }
      }
    });
  }
}

}  // namespace hoplan::kernels::detail
