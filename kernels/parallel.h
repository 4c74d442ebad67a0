#pragma once
// parallel_for over [0, n) on up to `threads` std::threads (0 = hardware concurrency).
// Chunks are contiguous and fixed by (n, threads), so results never depend on timing.
#include <algorithm>
#include <thread>
#include <vector>

namespace hoplan::kernels {

inline int default_threads() { return std::max(1u, std::thread::hardware_concurrency()); }

template <typename Body>
void parallel_for(int n, int threads, Body body) {
  if (threads <= 0) threads = default_threads();
  threads = std::min(threads, n);
  if (threads <= 1) {
    for (int i = 0; i < n; ++i) body(i);
    return;
  }
  std::vector<std::thread> pool;
  pool.reserve(static_cast<std::size_t>(threads - 1));
  auto run = [&](int k) {
    const int begin = static_cast<int>(static_cast<long>(n) * k / threads);
    const int end = static_cast<int>(static_cast<long>(n) * (k + 1) / threads);
    for (int i = begin; i < end; ++i) body(i);
  };
  for (int k = 1; k < threads; ++k) pool.emplace_back(run, k);
  run(0);
  for (auto& t : pool) t.join();
}

}  // namespace hoplan::kernels
