#include "kernels/detail/parallel.h"

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <mutex>
#include <vector>

namespace hoplan::kernels::detail {
namespace {

thread_local bool in_pool_task = false;

// Workers wait for a new generation, then take chunks from a shared counter until none
// are left; the caller takes chunks too and returns once every chunk has finished.
class Pool {
 public:
  Pool() {
    const int workers = hardware_threads() - 1;
    for (int i = 0; i < workers; ++i) threads_.emplace_back([this] { work(); });
  }
  ~Pool() {
    stop_.store(true);
    publish(generation_.load() + 1);
    for (auto& t : threads_) t.join();
  }

  // False when another thread holds the pool (the caller then runs inline).
  bool run(int chunks, int threads, void (*fn)(void*, int), void* ctx) {
    std::unique_lock lock(busy_, std::try_to_lock);
    if (!lock.owns_lock() || threads_.empty() || chunks > 0xffff) return false;
    const std::uint64_t gen = (generation_.load() + 1) & 0xffffffffu;
    fn_ = fn;
    ctx_ = ctx;
    error_ = nullptr;
    remaining_.store(chunks);
    // The caller holds the first seat; the workers take the rest, `threads` in all.
    max_seats_ = static_cast<std::uint32_t>(std::max(1, threads));
    seats_.store(gen << 32 | 1u);
    ticket_.store(gen << 32 | static_cast<std::uint64_t>(chunks) << 16);
    publish(gen);
    take_chunks(gen, true);
    while (remaining_.load(std::memory_order_acquire) > 0) spin_pause();
    if (error_) std::rethrow_exception(error_);
    return true;
  }

 private:
  // A new generation, then the wake-up under the sleepers' mutex (so none can miss it).
  void publish(std::uint64_t gen) {
    generation_.store(gen, std::memory_order_release);
    { std::lock_guard g(sleep_mu_); }
    sleep_cv_.notify_all();
  }

  static void spin_pause() {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#else
    std::this_thread::yield();
#endif
  }

  // The ticket holds generation (bits 32..63), chunk count (16..31) and the next chunk
  // (0..15), so a worker still finishing an old region can never claim a chunk of a new
  // one, and fn_ / ctx_ cannot change while a claimed chunk is unfinished.
  void take_chunks(std::uint64_t gen, bool caller) {
    if (!caller && !take_seat(gen)) return;
    in_pool_task = true;
    for (std::uint64_t t = ticket_.load();;) {
      if ((t >> 32) != gen || (t & 0xffff) >= ((t >> 16) & 0xffff)) break;
      if (!ticket_.compare_exchange_weak(t, t + 1)) continue;
      try {
        fn_(ctx_, static_cast<int>(t & 0xffff));
      } catch (...) {
        std::lock_guard g(error_mu_);
        if (!error_) error_ = std::current_exception();
      }
      remaining_.fetch_sub(1, std::memory_order_release);
      t = ticket_.load();
    }
    in_pool_task = false;
  }

  // A worker's seat in generation `gen`: the seat count carries its generation, so a
  // worker late from an earlier region can never take a seat of this one.
  bool take_seat(std::uint64_t gen) {
    for (std::uint64_t s = seats_.load();;) {
      if ((s >> 32) != gen || (s & 0xffffffffu) >= max_seats_) return false;
      if (seats_.compare_exchange_weak(s, s + 1)) return true;
    }
  }

  void work() {
    std::uint64_t seen = 0;  // the constructor's generation: a late-starting worker must not skip one
    for (;;) {
      // Spin a little first: the network issues its layers microseconds apart.
      for (int i = 0; i < 20000 && generation_.load(std::memory_order_acquire) == seen; ++i) spin_pause();
      {
        std::unique_lock lock(sleep_mu_);
        sleep_cv_.wait(lock, [&] { return generation_.load(std::memory_order_acquire) != seen; });
      }
      seen = generation_.load(std::memory_order_acquire);
      if (stop_.load()) return;
      take_chunks(seen, false);
    }
  }

  std::mutex busy_, error_mu_, sleep_mu_;
  std::condition_variable sleep_cv_;
  std::vector<std::thread> threads_;
  std::atomic<std::uint64_t> generation_{0};
  std::atomic<std::uint64_t> ticket_{0};
  std::atomic<int> remaining_{0};
  std::atomic<std::uint64_t> seats_{0};
  std::uint32_t max_seats_ = 1;  // written before the generation is published
  std::atomic<bool> stop_{false};
  void (*fn_)(void*, int) = nullptr;
  void* ctx_ = nullptr;
  std::exception_ptr error_;
};

}  // namespace

void run_chunks(int chunks, int threads, void (*fn)(void*, int), void* ctx) {
  if (!in_pool_task && threads > 1) {
    static Pool pool;
    if (pool.run(chunks, threads, fn, ctx)) return;
  }
  for (int k = 0; k < chunks; ++k) fn(ctx, k);
}

}  // namespace hoplan::kernels::detail
