#pragma once
// (A CPU building block of the kernels, like detail/gemm.h: not an op of its own.)
// parallel_for over [0, n) on up to `threads` threads (0 = hardware concurrency).
// Chunks are contiguous and fixed by (n, threads), so results never depend on timing or
// on which thread ran a chunk. The work goes to a persistent pool (starting threads per
// call cost ~50 us each, a few ms per network forward); a call made from inside a pool
// task, or while another thread holds the pool, runs its chunks inline.
#include <algorithm>
#include <atomic>
#include <thread>

namespace hoplan::kernels {

inline int hardware_threads() { return static_cast<int>(std::max(1u, std::thread::hardware_concurrency())); }
namespace detail {
inline std::atomic<int>& threads_override() {
  static std::atomic<int> n{0};
  return n;
}
}  // namespace detail
// What `threads = 0` means to every kernel: all cores, unless set_default_threads(n > 0)
// (benchmarks at one thread; a user sharing the machine).
inline int default_threads() {
  const int n = detail::threads_override().load(std::memory_order_relaxed);
  return n > 0 ? n : hardware_threads();
}
inline void set_default_threads(int n) { detail::threads_override().store(std::max(0, n)); }

namespace detail {
// Runs chunk(k) for k in [0, chunks) on the caller and at most threads - 1 pool workers,
// each taking the next chunk as it frees up; returns when all are done. `fn(ctx, k)` is
// the type-erased chunk.
void run_chunks(int chunks, int threads, void (*fn)(void*, int), void* ctx);
}  // namespace detail

// body(k) for each of `chunks` chunks, on at most `threads` threads (0 = default_threads()):
// more chunks than threads balance uneven work, as each thread takes the next chunk when
// it is done with one; a chunk's work is fixed by k alone, so results never depend on timing.
template <typename Body>
void parallel_chunks(int chunks, int threads, Body body) {
  if (threads <= 0) threads = default_threads();
  threads = std::min(threads, chunks);
  if (threads <= 1) {
    for (int k = 0; k < chunks; ++k) body(k);
    return;
  }
  detail::run_chunks(
      chunks, threads, [](void* p, int k) { (*static_cast<Body*>(p))(k); }, &body);
}

// body(i) for i in [0, n): one contiguous range of [0, n) a thread.
template <typename Body>
void parallel_for(int n, int threads, Body body) {
  if (threads <= 0) threads = default_threads();
  const int parts = std::max(1, std::min(threads, n));
  parallel_chunks(parts, parts, [&](int k) {
    const int begin = static_cast<int>(static_cast<long>(n) * k / parts);
    const int end = static_cast<int>(static_cast<long>(n) * (k + 1) / parts);
    for (int i = begin; i < end; ++i) body(i);
  });
}

}  // namespace hoplan::kernels
