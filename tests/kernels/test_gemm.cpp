// The packed GEMM under conv2d and linear (kernels/detail/gemm.h) against a double-
// precision triple loop, on shapes around its 6 x 16 tile and 256-deep panels.
#include <gtest/gtest.h>

#include <vector>

#include "kernels/detail/gemm.h"
#include "tests/equivalence/harness.h"

namespace hoplan {
namespace {

TEST(Gemm, MatchesNaiveOnEdgeShapes) {
  testing::sweep(61, 60, [](testing::Random& r, int) {
    const int m = r.integer(1, 20), n = r.integer(1, 70), k = r.integer(0, 600);
    const int lda = k + r.integer(0, 3), ldb = n + r.integer(0, 3), ldc = n + r.integer(0, 3);
    std::vector<float> a(static_cast<std::size_t>(m) * lda), b(static_cast<std::size_t>(std::max(k, 1)) * ldb),
        c(static_cast<std::size_t>(m) * ldc, 123.0f);
    for (float& v : a) v = static_cast<float>(r.uniform(-1, 1));
    for (float& v : b) v = static_cast<float>(r.uniform(-1, 1));
    kernels::gemm(m, n, k, a.data(), lda, b.data(), ldb, c.data(), ldc);
    for (int i = 0; i < m; ++i) {
      for (int j = 0; j < n; ++j) {
        double ref = 0;
        for (int q = 0; q < k; ++q) ref += static_cast<double>(a[static_cast<std::size_t>(i) * lda + q]) * b[static_cast<std::size_t>(q) * ldb + j];
        ASSERT_NEAR(c[static_cast<std::size_t>(i) * ldc + j], ref, 1e-5 * std::max(1.0, std::sqrt(static_cast<double>(k))))
            << m << "x" << n << "x" << k << " at " << i << "," << j;
      }
      for (int j = n; j < ldc; ++j) ASSERT_EQ(c[static_cast<std::size_t>(i) * ldc + j], 123.0f) << "wrote past n";
    }
  });
}

}  // namespace
}  // namespace hoplan
