// The reference check against libtorch: the same network built from the same random
// weights with libtorch's functional ops (BatchNorm unfolded, eval mode), outputs and
// C1..C5 compared by relative L2 error: CPU within 1e-4; GLSL on llvmpipe (small preset,
// 64 x 64 input) within 1e-3. libtorch is a test dependency only.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "host/nn/network.h"
#include "tests/support/torch_network.h"
#include "tests/equivalence/harness.h"
#include "tests/support/gl_fixture.h"

namespace hoplan::nn {
namespace {

void compare(const NetworkConfig& c, ops::ComputeDevice device, int size, double tolerance) {
  const Weights w = random_weights(c, 9);
  Tensor input({1, c.encoder.in_channels, size, size});
  testing::Random r(10);
  for (float& v : input.storage()) v = static_cast<float>(r.uniform(0, 1));
  Network net(c, w, device);
  const NetworkOutputs& ours = net.forward(input);
  const TorchOutputs theirs = torch_forward(c, torch_weights(w), torch::from_blob(input.data(), {1, c.encoder.in_channels, size, size}));
  for (int i = 0; i < 5; ++i) {
    EXPECT_LT(relative_l2(ours.features[static_cast<std::size_t>(i)], theirs.features[static_cast<std::size_t>(i)]), tolerance)
        << "C" << i + 1;
  }
  EXPECT_LT(relative_l2(ours.trajectory, theirs.trajectory), tolerance) << "trajectory";
  EXPECT_LT(relative_l2(ours.heatmap, theirs.heatmap), tolerance) << "heatmap";
  EXPECT_LT(relative_l2(ours.occupancy, theirs.occupancy), tolerance) << "occupancy";
  EXPECT_EQ(ours.heatmap.shape(), (Shape{1, c.steps, 2 * size, 2 * size}));
  EXPECT_EQ(ours.occupancy.shape(), (Shape{1, c.steps, size, size}));
}

TEST(NetworkLibtorch, SmallPresetCpuWithin1e4) {
  torch::set_num_threads(1);
  compare(network_preset("hoplan-r18-small"), ops::ComputeDevice(), 64, 1e-4);
}

TEST(NetworkLibtorch, R50CpuWithin1e4) {
  torch::set_num_threads(2);
  compare(network_preset("hoplan-r50"), ops::ComputeDevice(), 96, 1e-4);
}

// The benchmark's peer (BatchNorm folded, channels-last) computes the same network.
TEST(NetworkLibtorch, FoldedChannelsLastPeerIsTheSameNetwork) {
  torch::set_num_threads(1);
  const NetworkConfig c = network_preset("hoplan-r18-small");
  const Weights w = random_weights(c, 4);
  Tensor input({1, c.encoder.in_channels, 64, 64});
  testing::Random r(5);
  for (float& v : input.storage()) v = static_cast<float>(r.uniform(0, 1));
  const auto x = torch::from_blob(input.data(), {1, c.encoder.in_channels, 64, 64});
  const TorchOutputs plain = torch_forward(c, torch_weights(w), x);
  const TorchOutputs folded =
      torch_forward(c, folded_torch_weights(w), x.contiguous(torch::MemoryFormat::ChannelsLast));
  for (const auto& [a, b] : {std::pair{plain.heatmap, folded.heatmap}, std::pair{plain.trajectory, folded.trajectory},
                             std::pair{plain.features[4], folded.features[4]}}) {
    EXPECT_LT((a - b.contiguous()).norm().item<double>() / a.norm().item<double>(), 1e-5);
  }
}

TEST(NetworkLibtorch, SmallPresetGlslWithin1e3) {
  HOPLAN_REQUIRE_GL(rt);
  compare(network_preset("hoplan-r18-small"), testing::shared_gl_device(), 64, 1e-3);
}

// The neck's levels (hoplan infer --dump): named coarse to fine, GLSL = CPU within 1e-3.
TEST(Network, NeckLevelsOnBothDevices) {
  HOPLAN_REQUIRE_GL(rt);
  const NetworkConfig c = network_preset("hoplan-r18-small");
  const Weights w = random_weights(c, 2);
  Tensor input({1, c.encoder.in_channels, 64, 64});
  testing::Random r(3);
  for (float& v : input.storage()) v = static_cast<float>(r.uniform(0, 1));
  Network cpu(c, w, ops::ComputeDevice()), gpu(c, w, testing::shared_gl_device());
  cpu.forward(input);
  gpu.forward(input);
  const auto a = cpu.neck_levels(), b = gpu.neck_levels();
  ASSERT_EQ(a.size(), 6u);
  ASSERT_EQ(b.size(), 6u);
  EXPECT_EQ(a.front().first, "neck.level5");
  EXPECT_EQ(a.back().first, "neck.full");
  EXPECT_EQ(a.back().second.shape(), (Shape{1, c.neck_full, 64, 64}));
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].second.shape(), b[i].second.shape()) << a[i].first;
    double num = 0, den = 0;
    for (std::size_t j = 0; j < a[i].second.size(); ++j) {
      const double d = static_cast<double>(a[i].second.data()[j]) - b[i].second.data()[j];
      num += d * d;
      den += static_cast<double>(a[i].second.data()[j]) * a[i].second.data()[j];
    }
    EXPECT_LT(std::sqrt(num / std::max(den, 1e-30)), 1e-3) << a[i].first;
  }
}

TEST(Network, BadWeightsAndInputAreClearErrors) {
  const NetworkConfig c = network_preset("hoplan-r18-small");
  Weights w = random_weights(c, 1);
  w.erase("layer2.0.bn1.weight");
  w["extra.weight"] = {{1}, {0}};
  w["head.heatmap.bias"] = {{3}, {0, 0, 0}};
  try {
    Network net(c, w, ops::ComputeDevice());
    FAIL() << "accepted bad weights";
  } catch (const SafetensorsError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("missing tensors:\n  layer2.0.bn1.weight [64]"), std::string::npos) << m;
    EXPECT_NE(m.find("unexpected tensors:\n  extra.weight [1]"), std::string::npos) << m;
    EXPECT_NE(m.find("wrongly shaped tensors:\n  head.heatmap.bias: [3], expected [16]"), std::string::npos) << m;
  }
  // A torchvision state_dict's classifier is ignored, whatever its shape.
  Weights with_fc = random_weights(c, 1);
  with_fc["fc.weight"] = {{2, 2}, {0, 0, 0, 0}};
  with_fc["fc.bias"] = {{2}, {0, 0}};
  EXPECT_NO_THROW(Network(c, with_fc, ops::ComputeDevice()));
  Network net(c, random_weights(c, 1), ops::ComputeDevice());
  EXPECT_THROW(net.forward(Tensor({1, 5, 64, 64})), std::invalid_argument);
  EXPECT_THROW(net.forward(Tensor({1, 6, 60, 64})), std::invalid_argument);
  Tensor nan_input({1, 6, 64, 64});
  nan_input.at(0, 2, 3, 4) = NAN;
  EXPECT_THROW(net.forward(nan_input), std::invalid_argument);
  EXPECT_THROW(network_preset("hoplan-r101"), std::invalid_argument);
}

}  // namespace
}  // namespace hoplan::nn
