#pragma once
// SIMD helpers shared by the CPU kernels' hot loops: functions marked
// HOPLAN_SIMD_CLONES are compiled for AVX-512, AVX2 and baseline x86-64 and picked at
// load time (GCC target_clones); v16 is a 16-float GCC vector, lowered to one zmm, two
// ymm or four xmm registers by each clone. The AVX2 / AVX-512 clones may fuse a*b+c
// (GCC contracts by default), so results can differ from the baseline clone in the last
// bits; the tests compare with tolerances.
#include <cstdint>

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(__SANITIZE_ADDRESS__)
#define HOPLAN_SIMD_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define HOPLAN_SIMD_CLONES
#endif

// The vector types only live inside cloned functions (the helpers are always inlined),
// so GCC's note that passing them by value would change the ABI does not apply.
#pragma GCC diagnostic ignored "-Wpsabi"

namespace hoplan::kernels::detail {

typedef float v16 __attribute__((vector_size(64)));
typedef std::int32_t i16 __attribute__((vector_size(64)));
inline constexpr int kLanes = 16;

__attribute__((always_inline)) inline v16 load16(const float* p) {
  v16 v;
  __builtin_memcpy(&v, p, sizeof v);
  return v;
}

__attribute__((always_inline)) inline void store16(float* p, v16 v) { __builtin_memcpy(p, &v, sizeof v); }

}  // namespace hoplan::kernels::detail
