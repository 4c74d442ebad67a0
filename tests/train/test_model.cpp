// The libtorch training model against hoplan's runtime and the losses against hand
// computations (eq. 6-9 of the paper).
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>

#include "host/nn/network.h"
#include "host/train/model.h"
#include "tests/support/gl_fixture.h"
#include "tests/support/torch_network.h"

namespace hoplan::train {
namespace {

using nn::relative_l2;

// A model whose BatchNorm running statistics and weights have moved off their initial
// values (a few training steps on random data), so the fold at load is exercised.
Model trained_model(const nn::NetworkConfig& c) {
  Model m(c, 3);
  torch::manual_seed(1);
  torch::optim::Adam opt(m.parameters(), torch::optim::AdamOptions(1e-2));
  for (int i = 0; i < 3; ++i) {
    const auto x = torch::rand({2, c.encoder.in_channels, 64, 64});
    const Outputs o = m.forward(x, true);
    const auto loss = o.trajectory.pow(2).mean() + o.heatmap.mean() + o.occupancy.mean();
    opt.zero_grad();
    loss.backward();
    opt.step();
  }
  return m;
}

void expect_export_matches(ops::ComputeDevice device, double tolerance) {
  torch::set_num_threads(1);
  const nn::NetworkConfig c = nn::network_preset("hoplan-r18-small");
  Model m = trained_model(c);
  nn::Network net(c, m.export_weights(), std::move(device));
  Tensor input({1, c.encoder.in_channels, 64, 64});
  torch::manual_seed(7);
  const torch::Tensor x = torch::rand({1, c.encoder.in_channels, 64, 64});
  std::copy(x.data_ptr<float>(), x.data_ptr<float>() + x.numel(), input.data());
  const nn::NetworkOutputs& ours = net.forward(input);
  const Outputs theirs = m.eval_forward(x);
  EXPECT_LT(relative_l2(ours.trajectory, theirs.trajectory), tolerance) << "trajectory";
  EXPECT_LT(relative_l2(ours.heatmap, theirs.heatmap), tolerance) << "heatmap";
  EXPECT_LT(relative_l2(ours.occupancy, theirs.occupancy), tolerance) << "occupancy";
  // Not trivially equal: the trajectory is not all zeros.
  EXPECT_GT(theirs.trajectory.abs().max().item<double>(), 1e-3);
}

TEST(TrainModel, TensorNamesAndShapesAreTheRuntimes) {
  const nn::NetworkConfig c = nn::network_preset("hoplan-r18-small");
  const Model m(c, 1);
  const auto exported = m.export_weights();
  const auto expected = nn::network_tensors(c);
  ASSERT_EQ(exported.size(), expected.size());
  for (const auto& [name, shape] : expected) {
    ASSERT_TRUE(exported.count(name)) << name;
    EXPECT_EQ(exported.at(name).shape, shape) << name;
  }
}

TEST(TrainModel, ExportEqualsLibtorchEvalOnCpuWithin1e4) { expect_export_matches(ops::ComputeDevice(), 1e-4); }

TEST(TrainModel, ExportEqualsLibtorchEvalOnGlslWithin1e3) {
  HOPLAN_REQUIRE_GL(rt);
  expect_export_matches(testing::shared_gl_device(), 1e-3);
}

TEST(TrainModel, ExportedWeightsLoadBackToTheSameModel) {
  torch::set_num_threads(1);
  const nn::NetworkConfig c = nn::network_preset("hoplan-r18-small");
  Model a = trained_model(c);
  Model b(c, a.export_weights());
  const auto x = torch::rand({1, c.encoder.in_channels, 64, 64});
  const Outputs oa = a.eval_forward(x), ob = b.eval_forward(x);
  EXPECT_LT((oa.trajectory - ob.trajectory).abs().max().item<double>(), 1e-4);
  EXPECT_LT((oa.heatmap - ob.heatmap).abs().max().item<double>(), 1e-6);
}

TEST(TrainModel, InitialisationIsDeterministicPerSeed) {
  const nn::NetworkConfig c = nn::network_preset("hoplan-r18-small");
  Model a(c, 5), b(c, 5), d(c, 6);
  EXPECT_TRUE(torch::equal(a.params().at("layer2.0.conv1.weight"), b.params().at("layer2.0.conv1.weight")));
  EXPECT_FALSE(torch::equal(a.params().at("layer2.0.conv1.weight"), d.params().at("layer2.0.conv1.weight")));
}

// ---- losses: closed forms ----

torch::Tensor logit(double p) { return torch::tensor(static_cast<float>(std::log(p / (1 - p)))); }

TEST(Losses, ImitationIsExponentiallyWeightedL1) {
  // T = 2, alpha = -2: weights exp(1 / -4) and exp(2 / -4).
  const auto pred = torch::tensor({1.0f, 2.0f, 0.5f, 0.0f, 0.0f, 0.0f}).view({1, 6});
  const auto target = torch::tensor({0.0f, 0.0f, 0.0f, 1.0f, 0.0f, 0.0f}).view({1, 6});
  const double expected = 3.5 * std::exp(-0.25) + 1.0 * std::exp(-0.5);  // 3.33236
  EXPECT_NEAR(imitation_loss(pred, target, -2.0).item<double>(), expected, 1e-5);
  // Averaged over the batch: two copies give the same value.
  EXPECT_NEAR(imitation_loss(torch::cat({pred, pred}), torch::cat({target, target}), -2.0).item<double>(), expected, 1e-5);
}

TEST(Losses, FocalIsCenterNetsPenaltyReducedForm) {
  // One step, two pixels: a positive at p = 0.8 and a negative at p = 0.3 with target
  // 0.5: (-(0.2)^2 log 0.8 - (1 - 0.5)^4 0.3^2 log 0.7) / 1 positive.
  const auto logits = torch::stack({logit(0.8), logit(0.3)}).view({1, 1, 1, 2});
  const auto target = torch::tensor({1.0f, 0.5f}).view({1, 1, 1, 2});
  const double expected = -0.04 * std::log(0.8) - 0.0625 * 0.09 * std::log(0.7);  // 0.0109320
  EXPECT_NEAR(heatmap_loss(logits, target, 2, 4).item<double>(), expected, 1e-6);
  // No positive: normalised by 1, not 0.
  const auto none = torch::tensor({0.0f, 0.0f}).view({1, 1, 1, 2});
  EXPECT_NEAR(heatmap_loss(logits, none, 2, 4).item<double>(), -0.64 * std::log(0.2) - 0.09 * std::log(0.7), 1e-5);
}

TEST(Losses, FocalGradientEqualsAutogradOfTheDenseForm) {
  torch::manual_seed(3);
  const auto x = (3 * torch::randn({2, 3, 8, 8})).requires_grad_(true);
  auto target = torch::rand({2, 3, 8, 8}) * 0.9;
  target.index_put_({0, 1, 2, 3}, 1.0f);
  target.index_put_({1, 2, 5, 5}, 1.0f);
  target.index_put_({1, 2, 6, 1}, 1.0f);
  // The dense reference.
  const auto pos = target.eq(1.0f).to(torch::kFloat32);
  const auto p = torch::sigmoid(x);
  const auto dense = (-(1 - p).pow(2) * torch::log_sigmoid(x) * pos -
                      (1 - target).pow(4) * p.pow(2) * torch::log_sigmoid(-x) * (1 - pos))
                         .sum({2, 3}) /
                     pos.sum({2, 3}).clamp_min(1.0);
  const auto ref = dense.sum(1).mean();
  const auto gref = torch::autograd::grad({ref}, {x})[0];
  const auto x2 = x.detach().clone().requires_grad_(true);
  const auto ours = heatmap_loss(x2, target, 2, 4);
  ours.backward();
  EXPECT_NEAR(ours.item<double>(), ref.item<double>(), 1e-4 * ref.item<double>());
  EXPECT_LT((x2.grad() - gref).abs().max().item<double>(), 1e-5);
}

TEST(Losses, OccupancyIsMeanBinaryCrossEntropyPerStepSummedOverSteps) {
  // Two steps of one pixel each: -log 0.8 (target 1) and -log 0.7 (p 0.3, target 0).
  const auto logits = torch::stack({logit(0.8), logit(0.3)}).view({1, 2, 1, 1});
  const auto target = torch::tensor({1.0f, 0.0f}).view({1, 2, 1, 1});
  EXPECT_NEAR(occupancy_loss(logits, target).item<double>(), -std::log(0.8) - std::log(0.7), 1e-5);
}

TEST(Losses, TotalIsTheWeightedSumAndNoHeatmapDropsIt) {
  torch::manual_seed(2);
  Outputs o{torch::randn({1, 48}), torch::randn({1, 16, 8, 8}), torch::randn({1, 16, 4, 4})};
  const auto traj = torch::randn({1, 48}), heat = torch::rand({1, 16, 8, 8}) * 0.5, occ = torch::rand({1, 16, 4, 4}).round();
  LossWeights w;
  const Losses l = compute_losses(o, traj, heat, occ, w);
  EXPECT_NEAR(l.total.item<double>(),
              l.imitation.item<double>() + l.heatmap.item<double>() + 100 * l.occupancy.item<double>(), 1e-3);
  w.heatmap = 0;
  const Losses n = compute_losses(o, traj, heat, occ, w);
  EXPECT_NEAR(n.total.item<double>(), n.imitation.item<double>() + 100 * n.occupancy.item<double>(), 1e-3);
}

}  // namespace
}  // namespace hoplan::train
