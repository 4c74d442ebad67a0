// The "all buffers allocated once and reused": after warm-up, a CPU forward pass
// makes no heap allocation at all (every operator new in this binary is counted).
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "host/nn/network.h"
#include "tests/equivalence/harness.h"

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

namespace hoplan::nn {
namespace {

TEST(NetworkAllocations, NonePerCpuForwardAfterWarmUp) {
  for (const char* preset : {"hoplan-r18-small", "hoplan-r50"}) {
    const NetworkConfig c = network_preset(preset);
    Network net(c, random_weights(c, 1), ops::ComputeDevice());
    Tensor input({1, c.encoder.in_channels, 64, 64});
    testing::Random r(2);
    for (float& v : input.storage()) v = static_cast<float>(r.uniform(0, 1));
    net.forward(input);
    net.forward(input);
    const long before = g_allocations.load();
    const NetworkOutputs& out = net.forward(input);
    EXPECT_EQ(g_allocations.load() - before, 0) << preset;
    EXPECT_EQ(out.heatmap.shape(), (Shape{1, c.steps, 128, 128}));
  }
}

}  // namespace
}  // namespace hoplan::nn
