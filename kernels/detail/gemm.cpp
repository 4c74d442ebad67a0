#include "kernels/detail/gemm.h"

#include <algorithm>

#include "kernels/detail/simd.h"

namespace hoplan::kernels {
namespace {

using detail::load16;
using detail::v16;
constexpr int kMr = 6;    // rows of C per micro-tile
constexpr int kNr = 16;   // columns of C per micro-tile (one 16-float vector)
constexpr int kKc = 256;  // depth of a packed B panel (kKc x kNr floats = 16 KiB, L1-resident)

HOPLAN_SIMD_CLONES
void gemm_kernel(int m, int n, int k, const float* a, int lda, const float* b, int ldb, float* c, int ldc,
                 float* packed) {
  static const float zeros[kKc] = {};
  for (int k0 = 0; k0 < k; k0 += kKc) {
    const int kc = std::min(kKc, k - k0);
    for (int j0 = 0; j0 < n; j0 += kNr) {
      const int nr = std::min(kNr, n - j0);
      // Pack B[k0 : k0 + kc, j0 : j0 + nr] into kc rows of 16 (zero-padded).
      for (int kk = 0; kk < kc; ++kk) {
        const float* src = b + static_cast<long>(k0 + kk) * ldb + j0;
        float* dst = packed + kk * kNr;
        int j = 0;
        for (; j < nr; ++j) dst[j] = src[j];
        for (; j < kNr; ++j) dst[j] = 0.0f;
      }
      for (int i0 = 0; i0 < m; i0 += kMr) {
        const int mr = std::min(kMr, m - i0);
        const float* rows[kMr];
        for (int r = 0; r < kMr; ++r) rows[r] = r < mr ? a + static_cast<long>(i0 + r) * lda + k0 : zeros;
        v16 acc[kMr] = {};
        for (int kk = 0; kk < kc; ++kk) {
          const v16 bv = load16(packed + kk * kNr);
          for (int r = 0; r < kMr; ++r) acc[r] += rows[r][kk] * bv;
        }
        for (int r = 0; r < mr; ++r) {
          float tmp[kNr];
          __builtin_memcpy(tmp, &acc[r], sizeof tmp);
          float* dst = c + static_cast<long>(i0 + r) * ldc + j0;
          if (k0 == 0) {
            for (int j = 0; j < nr; ++j) dst[j] = tmp[j];
          } else {
            for (int j = 0; j < nr; ++j) dst[j] += tmp[j];
          }
        }
      }
    }
  }
}

}  // namespace

void gemm(int m, int n, int k, const float* a, int lda, const float* b, int ldb, float* c, int ldc) {
  if (m <= 0 || n <= 0) return;
  if (k <= 0) {
    for (int i = 0; i < m; ++i) std::fill(c + static_cast<long>(i) * ldc, c + static_cast<long>(i) * ldc + n, 0.0f);
    return;
  }
  // The packed panel lives on the caller's stack: 16 KiB, no allocation, nothing shared.
  alignas(64) float packed[kKc * kNr];
  gemm_kernel(m, n, k, a, lda, b, ldb, c, ldc, packed);
}

}  // namespace hoplan::kernels
