// The "all buffers allocated once and reused": after warm-up, a CPU forward pass
// makes no heap allocation at all (every operator new in this binary is counted).
#include <gtest/gtest.h>

#include "host/nn/network.h"
#include "tests/equivalence/harness.h"
#include "tests/support/allocation_counter.h"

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
    const long before = test::allocations_so_far();
    const NetworkOutputs& out = net.forward(input);
    EXPECT_EQ(test::allocations_so_far() - before, 0) << preset;
    EXPECT_EQ(out.heatmap.shape(), (Shape{1, c.steps, 128, 128}));
  }
}

}  // namespace
}  // namespace hoplan::nn
