// kernels/detail/parallel.h (a CPU building block of the kernels, not an op): every
// index runs exactly once on the pool, nested and concurrent callers (run inline) too,
// and a chunk's exception reaches the caller.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <mutex>
#include <set>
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

// More chunks than threads (the kernels hand out 4 a thread): every chunk once, and never
// more than `threads` of them at a time, so a kernel asked for one thread uses one core
// (they once ran on every pool worker whatever the count, and "1 thread" benchmarks used 2).
TEST(ParallelChunks, EveryChunkOnceOnAtMostTheThreadsAskedFor) {
  for (int threads : {1, 2, 3}) {
    for (int chunks : {1, 4, 13, 64}) {
      std::vector<std::atomic<int>> hits(static_cast<std::size_t>(chunks));
      std::atomic<int> active{0}, most{0};
      std::mutex mu;
      std::set<std::thread::id> ran_on;
      kernels::parallel_chunks(chunks, threads, [&](int k) {
        const int now = ++active;
        for (int seen = most.load(); now > seen && !most.compare_exchange_weak(seen, now);) {
        }
        {
          std::lock_guard g(mu);
          ran_on.insert(std::this_thread::get_id());
        }
        // Long enough that an idle worker would join in if it were allowed to.
        const auto until = std::chrono::steady_clock::now() + std::chrono::microseconds(200);
        while (std::chrono::steady_clock::now() < until) {
        }
        hits[static_cast<std::size_t>(k)]++;
        --active;
      });
      for (int k = 0; k < chunks; ++k) ASSERT_EQ(hits[static_cast<std::size_t>(k)].load(), 1) << chunks << " on " << threads;
      EXPECT_LE(most.load(), threads) << chunks << " chunks";
      EXPECT_LE(static_cast<int>(ran_on.size()), threads) << chunks << " chunks";
      if (threads == 1) {
        EXPECT_EQ(*ran_on.begin(), std::this_thread::get_id());
      }
    }
  }
}

}  // namespace
}  // namespace hoplan
