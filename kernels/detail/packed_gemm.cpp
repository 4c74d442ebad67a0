#include "kernels/detail/packed_gemm.h"

#include <algorithm>
#include <atomic>
#include <cstring>
#include <stdexcept>

// The vector types only live inside the ISA-specific functions (the helpers are always
// inlined into them), so GCC's note that passing them by value changes the ABI does not apply.
#pragma GCC diagnostic ignored "-Wpsabi"

namespace hoplan::kernels::detail {
namespace {

typedef float v16 __attribute__((vector_size(64)));
typedef float v8 __attribute__((vector_size(32)));
typedef float v4 __attribute__((vector_size(16)));

template <typename V>
__attribute__((always_inline)) inline V load(const float* p) {
  V v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
template <typename V>
__attribute__((always_inline)) inline void store(float* p, V v) {
  std::memcpy(p, &v, sizeof v);
}

// Columns [col0, col0 + NV * lanes) of an MR x (NV * lanes) tile: MR x NV vector
// accumulators over kc steps; step kk reads MR weights at a + kk * MR and a B row at
// brow(kk) + col0.
template <typename V, int NV, int MR, typename BRow>
__attribute__((always_inline)) inline void tile_columns(int kc, const float* a, BRow brow, int col0, float* c,
                                                        std::ptrdiff_t ldc, int mr, int nr, bool accumulate, bool last,
                                                        const Epilogue& e, int row0) {
  constexpr int L = sizeof(V) / sizeof(float);
  V acc[MR][NV];
#pragma GCC unroll 14
  for (int r = 0; r < MR; ++r)
    for (int v = 0; v < NV; ++v) acc[r][v] = V{};
  for (int kk = 0; kk < kc; ++kk) {
    V bv[NV];
    const float* b = brow(kk) + col0;
    for (int v = 0; v < NV; ++v) bv[v] = load<V>(b + v * L);
    const float* ak = a + kk * MR;
#pragma GCC unroll 14
    for (int r = 0; r < MR; ++r) {
      const float s = ak[r];
      for (int v = 0; v < NV; ++v) acc[r][v] += s * bv[v];
    }
  }
  const int cols = std::min(NV * L, nr - col0);
  if (cols <= 0) return;
  for (int r = 0; r < mr; ++r) {
    float* dst = c + r * ldc + col0;
    const float* res = e.residual ? e.residual + r * ldc + col0 : nullptr;
    const V bias = V{} + (last && e.bias ? e.bias[row0 + r] : 0.0f);
    if (cols == NV * L) {
      for (int v = 0; v < NV; ++v) {
        V x = acc[r][v];
        if (accumulate) x += load<V>(dst + v * L);
        if (last) {
          x += bias;
          if (res) x += load<V>(res + v * L);
          if (e.relu) x = x > V{} ? x : V{};
        }
        store<V>(dst + v * L, x);
      }
    } else {  // a partial tile: through a buffer, only the valid columns
      float tmp[NV * L];
      std::memcpy(tmp, acc[r], sizeof tmp);
      for (int j = 0; j < cols; ++j) {
        float x = tmp[j] + (accumulate ? dst[j] : 0.0f);
        if (last) {
          x += bias[0];
          if (res) x += res[j];
          if (e.relu) x = std::max(x, 0.0f);
        }
        dst[j] = x;
      }
    }
  }
}

// The packed GEMM's B rows: panel rows of kNr floats.
struct PanelRows {
  const float* b;
  const float* operator()(int kk) const { return b + kk * kNr; }
};
// The direct convolution's B rows: the input itself, at one offset per tap.
struct TapRows {
  const float* base;
  const int* offsets;
  const float* operator()(int kk) const { return base + offsets[kk]; }
};

#define HOPLAN_TILE_ARGS                                                                                       \
  int kc, const float *a, const float *b, float *c, std::ptrdiff_t ldc, int mr, int nr, bool accumulate, bool last, \
      const Epilogue &e, int row0

__attribute__((target("avx512f,fma"))) void tile_avx512(HOPLAN_TILE_ARGS) {
  tile_columns<v16, 2, kMr>(kc, a, PanelRows{b}, 0, c, ldc, mr, nr, accumulate, last, e, row0);
}
__attribute__((target("avx2,fma"))) void tile_avx2(HOPLAN_TILE_ARGS) {
  for (int col0 = 0; col0 < nr; col0 += 8)
    tile_columns<v8, 1, kMr>(kc, a, PanelRows{b}, col0, c, ldc, mr, nr, accumulate, last, e, row0);
}
void tile_sse2(HOPLAN_TILE_ARGS) {
  for (int col0 = 0; col0 < nr; col0 += 4)
    tile_columns<v4, 1, kMr>(kc, a, PanelRows{b}, col0, c, ldc, mr, nr, accumulate, last, e, row0);
}

#define HOPLAN_OFFSET_ARGS \
  int kc, const float *a, const float *base, const int *offsets, float *c, std::ptrdiff_t ldc, int mr, int nr, bool accumulate

__attribute__((target("avx512f,fma"))) void offset_avx512(HOPLAN_OFFSET_ARGS) {
  tile_columns<v16, 2, kMr>(kc, a, TapRows{base, offsets}, 0, c, ldc, mr, nr, accumulate, false, Epilogue{}, 0);
}
__attribute__((target("avx2,fma"))) void offset_avx2(HOPLAN_OFFSET_ARGS) {
  for (int col0 = 0; col0 < nr; col0 += 8)
    tile_columns<v8, 1, kMr>(kc, a, TapRows{base, offsets}, col0, c, ldc, mr, nr, accumulate, false, Epilogue{}, 0);
}
void offset_sse2(HOPLAN_OFFSET_ARGS) {
  for (int col0 = 0; col0 < nr; col0 += 4)
    tile_columns<v4, 1, kMr>(kc, a, TapRows{base, offsets}, col0, c, ldc, mr, nr, accumulate, false, Epilogue{}, 0);
}

#define HOPLAN_DIRECT_ARGS                                                                                 \
  int k, const float *a, const float *base, const int *offsets, float *c, std::ptrdiff_t ldc, int mr, int nr, \
      const Epilogue &e, int row0

__attribute__((target("avx512f,fma"))) void direct_avx512(HOPLAN_DIRECT_ARGS) {
  tile_columns<v16, 3, kDirectMr>(k, a, TapRows{base, offsets}, 0, c, ldc, mr, nr, false, true, e, row0);
}
__attribute__((target("avx2,fma"))) void direct_avx2(HOPLAN_DIRECT_ARGS) {
  for (int col0 = 0; col0 < nr; col0 += 8)
    tile_columns<v8, 1, kDirectMr>(k, a, TapRows{base, offsets}, col0, c, ldc, mr, nr, false, true, e, row0);
}
void direct_sse2(HOPLAN_DIRECT_ARGS) {
  for (int col0 = 0; col0 < nr; col0 += 4)
    tile_columns<v4, 1, kDirectMr>(k, a, TapRows{base, offsets}, col0, c, ldc, mr, nr, false, true, e, row0);
}

bool cpu_has(Isa isa) {
#if defined(__x86_64__) && defined(__GNUC__)
  if (isa == Isa::Avx512) return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("fma");
  if (isa == Isa::Avx2) return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return true;
#else
  return isa == Isa::Sse2;
#endif
}

Isa best_isa() { return cpu_has(Isa::Avx512) ? Isa::Avx512 : cpu_has(Isa::Avx2) ? Isa::Avx2 : Isa::Sse2; }

std::atomic<Isa>& current_isa() {
  static std::atomic<Isa> isa{best_isa()};
  return isa;
}

}  // namespace

std::vector<int> depth_blocks(int k) {
  const int blocks = std::max(1, (k + kKc - 1) / kKc);
  std::vector<int> begin;
  for (int b = 0; b <= blocks; ++b) begin.push_back(static_cast<int>(static_cast<long>(k) * b / blocks));
  return begin;
}

void pack_a(const float* a, int m, int k, int lda, PackedA& p) {
  p.m = m;
  p.k = k;
  p.k_begin = depth_blocks(k);
  p.data.assign(static_cast<std::size_t>(p.panels()) * kMr * std::max(k, 1), 0.0f);
  for (int b = 0; b < p.blocks(); ++b) {
    const int k0 = p.k_begin[static_cast<std::size_t>(b)], kc = p.k_begin[static_cast<std::size_t>(b) + 1] - k0;
    for (int q = 0; q < p.panels(); ++q) {
      float* dst = const_cast<float*>(p.panel(b, q));
      for (int r = 0; r < kMr && q * kMr + r < m; ++r) {
        const float* src = a + static_cast<std::size_t>(q * kMr + r) * lda + k0;
        for (int kk = 0; kk < kc; ++kk) dst[kk * kMr + r] = src[kk];
      }
    }
  }
}

void micro_tile(int kc, const float* a_panel, const float* b_panel, float* c, std::ptrdiff_t ldc, int mr, int nr,
                bool accumulate, bool last, const Epilogue& e, int row0) {
  switch (current_isa().load(std::memory_order_relaxed)) {
    case Isa::Avx512: return tile_avx512(kc, a_panel, b_panel, c, ldc, mr, nr, accumulate, last, e, row0);
    case Isa::Avx2: return tile_avx2(kc, a_panel, b_panel, c, ldc, mr, nr, accumulate, last, e, row0);
    case Isa::Sse2: return tile_sse2(kc, a_panel, b_panel, c, ldc, mr, nr, accumulate, last, e, row0);
  }
}

void pack_direct_a(const float* a, int m, int k, int lda, DirectA& p) {
  p.m = m;
  p.k = k;
  p.data.assign(static_cast<std::size_t>(p.panels()) * kDirectMr * std::max(k, 1), 0.0f);
  for (int q = 0; q < p.panels(); ++q) {
    float* dst = p.data.data() + static_cast<std::size_t>(q) * k * kDirectMr;
    for (int r = 0; r < kDirectMr && q * kDirectMr + r < m; ++r) {
      const float* src = a + static_cast<std::size_t>(q * kDirectMr + r) * lda;
      for (int kk = 0; kk < k; ++kk) dst[kk * kDirectMr + r] = src[kk];
    }
  }
}

void offset_tile(int kc, const float* a_panel, const float* base, const int* offsets, float* c, std::ptrdiff_t ldc,
                 int mr, int nr, bool accumulate) {
  switch (current_isa().load(std::memory_order_relaxed)) {
    case Isa::Avx512: return offset_avx512(kc, a_panel, base, offsets, c, ldc, mr, nr, accumulate);
    case Isa::Avx2: return offset_avx2(kc, a_panel, base, offsets, c, ldc, mr, nr, accumulate);
    case Isa::Sse2: return offset_sse2(kc, a_panel, base, offsets, c, ldc, mr, nr, accumulate);
  }
}

void direct_tile(int k, const float* a_panel, const float* base, const int* offsets, float* c, std::ptrdiff_t ldc,
                 int mr, int nr, const Epilogue& e, int row0) {
  switch (current_isa().load(std::memory_order_relaxed)) {
    case Isa::Avx512: return direct_avx512(k, a_panel, base, offsets, c, ldc, mr, nr, e, row0);
    case Isa::Avx2: return direct_avx2(k, a_panel, base, offsets, c, ldc, mr, nr, e, row0);
    case Isa::Sse2: return direct_sse2(k, a_panel, base, offsets, c, ldc, mr, nr, e, row0);
  }
}

Isa gemm_isa() { return current_isa().load(); }

Isa gemm_isa_best() { return best_isa(); }

void force_gemm_isa(Isa isa) {
  if (!cpu_has(isa)) throw std::invalid_argument(std::string("this CPU has no ") + isa_name(isa));
  current_isa().store(isa);
}

const char* isa_name(Isa isa) {
  switch (isa) {
    case Isa::Avx512: return "AVX-512";
    case Isa::Avx2: return "AVX2";
    case Isa::Sse2: return "SSE2";
  }
  return "?";
}

}  // namespace hoplan::kernels::detail
