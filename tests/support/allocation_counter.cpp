// The replaced global operator new behind test::allocations_so_far(); linked only into the
// allocation tests (a binary holds one replacement).
#include "tests/support/allocation_counter.h"

#include <atomic>
#include <cstdlib>
#include <new>

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

// Not inlined: GCC would otherwise see malloc'd memory meet a sized delete and warn
// (-Wmismatched-new-delete), though both sides of the pair are these.
__attribute__((noinline)) void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
__attribute__((noinline)) void operator delete(void* p) noexcept { std::free(p); }
__attribute__((noinline)) void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace hoplan::test {
long allocations_so_far() { return g_allocations.load(); }
}  // namespace hoplan::test
