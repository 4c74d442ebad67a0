// kernels/detail/parallel.h (a CPU building block of the kernels, not an op): every
// index runs exactly once on the pool, nested and concurrent callers (run inline) too,
// and a chunk's exception reaches the caller.
#include <gtest/gtest.h>

#include <atomic>
#include <stdexcept>
#include <thread>
#include <vector>

#include "kernels/detail/parallel.h"

namespace hoplan {
namespace {

TEST(ParallelFor, EveryIndexOnceForAnyThreadCount) {
  for (int threads : {0, 1, 2, 3, 7}) {
    for (int n : {0, 1, 2, 5, 100}) {
      std::vector<std::atomic<int>> hits(static_cast<std::size_t>(n));
      kernels::parallel_for(n, threads, [&](int i) { hits[static_cast<std::size_t>(i)]++; });
      for (int i = 0; i < n; ++i) ASSERT_EQ(hits[static_cast<std::size_t>(i)].load(), 1) << n << " on " << threads;
    }
  }
}

TEST(ParallelFor, NestedAndConcurrentCallersComplete) {
  std::atomic<long> sum{0};
  auto nested = [&] {
    kernels::parallel_for(8, 2, [&](int i) {
      kernels::parallel_for(10, 2, [&](int j) { sum += i * 10 + j; });  // inline inside a pool task
    });
  };
  std::thread other([&] {
    for (int r = 0; r < 50; ++r) nested();
  });
  for (int r = 0; r < 50; ++r) nested();
  other.join();
  EXPECT_EQ(sum.load(), 100L * (79 * 80 / 2));
}

TEST(ParallelFor, ChunkExceptionReachesTheCaller) {
  EXPECT_THROW(kernels::parallel_for(16, 2,
                                     [](int i) {
                                       if (i == 13) throw std::runtime_error("chunk failed");
                                     }),
               std::runtime_error);
  int after = 0;  // the pool still works
  kernels::parallel_for(4, 2, [&](int) { __atomic_add_fetch(&after, 1, __ATOMIC_RELAXED); });
  EXPECT_EQ(after, 4);
}

}  // namespace
}  // namespace hoplan
