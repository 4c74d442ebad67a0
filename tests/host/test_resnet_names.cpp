// The encoder's torchvision weight names: parameter counts equal torchvision's, and
// BatchNorm folding equals convolution followed by BatchNorm.
#include <gtest/gtest.h>

#include <cmath>

#include "host/nn/resnet.h"
#include "host/tensor/tensor.h"
#include "kernels/conv2d.h"
#include "tests/equivalence/harness.h"

namespace hoplan::nn {
namespace {

// Parameters only (weights and BatchNorm affine), as sum(p.numel() for p in
// model.parameters()) counts them, minus torchvision's fc layer.
std::int64_t parameters(const TensorShapes& t) {
  std::int64_t n = 0;
  for (const auto& [name, shape] : t) {
    if (name.find("running_") != std::string::npos) continue;
    std::int64_t c = 1;
    for (auto d : shape) c *= d;
    n += c;
  }
  return n;
}

TEST(ResnetNames, ParameterCountsMatchTorchvision) {
  // torchvision: resnet18 11,689,512, resnet34 21,797,672, resnet50 25,557,032 in all,
  // with fc = 512*1000+1000 (18, 34) or 2048*1000+1000 (50).
  EXPECT_EQ(parameters(resnet_encoder_tensors({18, 1.0, 3})), 11689512 - 513000);
  EXPECT_EQ(parameters(resnet_encoder_tensors({34, 1.0, 3})), 21797672 - 513000);
  EXPECT_EQ(parameters(resnet_encoder_tensors({50, 1.0, 3})), 25557032 - 2049000);
  const TensorShapes r50 = resnet_encoder_tensors({50, 1.0, 6});
  EXPECT_EQ(r50.at("conv1.weight"), (std::vector<std::int64_t>{64, 6, 7, 7}));
  EXPECT_EQ(r50.at("layer1.0.downsample.0.weight"), (std::vector<std::int64_t>{256, 64, 1, 1}));
  EXPECT_EQ(r50.at("layer4.2.conv3.weight"), (std::vector<std::int64_t>{2048, 512, 1, 1}));
  EXPECT_EQ(r50.at("layer3.5.bn2.running_var"), (std::vector<std::int64_t>{256}));
  EXPECT_EQ(r50.count("layer1.1.downsample.0.weight"), 0u);
  EXPECT_EQ(resnet_stage_channels({50, 1.0, 6}), (std::vector<int>{64, 256, 512, 1024, 2048}));
  EXPECT_EQ(resnet_stage_channels({18, 0.5, 6}), (std::vector<int>{32, 32, 64, 128, 256}));
  EXPECT_EQ(resnet_encoder_tensors({18, 1.0, 6}).count("layer1.0.downsample.0.weight"), 0u);
  EXPECT_THROW(resnet_encoder_tensors({101, 1.0, 6}), std::invalid_argument);
  EXPECT_TRUE(is_ignored_tensor("layer1.0.bn1.num_batches_tracked"));
  EXPECT_FALSE(is_ignored_tensor("layer1.0.bn1.weight"));
  EXPECT_TRUE(is_ignored_tensor("fc.weight"));
  EXPECT_TRUE(is_ignored_tensor("fc.bias"));
  EXPECT_FALSE(is_ignored_tensor("head.trajectory.fc1.weight"));
}

TEST(ResnetNames, FoldedBatchNormEqualsConvThenBatchNorm) {
  testing::Random r(4);
  const int cin = 3, cout = 5;
  Tensor in({1, cin, 9, 9}), w({cout, cin, 3, 3});
  for (float& v : in.storage()) v = static_cast<float>(r.uniform(-1, 1));
  for (float& v : w.storage()) v = static_cast<float>(r.uniform(-1, 1));
  std::vector<float> gamma(cout), beta(cout), mean(cout), var(cout);
  for (int c = 0; c < cout; ++c) {
    gamma[static_cast<std::size_t>(c)] = static_cast<float>(r.uniform(0.5, 2));
    beta[static_cast<std::size_t>(c)] = static_cast<float>(r.uniform(-1, 1));
    mean[static_cast<std::size_t>(c)] = static_cast<float>(r.uniform(-1, 1));
    var[static_cast<std::size_t>(c)] = static_cast<float>(r.uniform(0.1, 3));
  }
  kernels::Conv2dParams p;
  p.pad_h = p.pad_w = 1;
  Tensor plain({1, cout, 9, 9}), folded({1, cout, 9, 9});
  kernels::conv2d_reference_cpu(in.view(), w.view(), {}, nullptr, p, plain.view());
  for (int c = 0; c < cout; ++c) {
    const auto i = static_cast<std::size_t>(c);
    for (int k = 0; k < 81; ++k) {
      float& v = plain.storage()[i * 81 + static_cast<std::size_t>(k)];
      v = gamma[i] * (v - mean[i]) / std::sqrt(var[i] + 1e-5f) + beta[i];
    }
  }
  std::vector<float> fw = w.storage(), fb;
  fold_batchnorm(fw, fb, gamma, beta, mean, var);
  Tensor wf({cout, cin, 3, 3});
  wf.storage() = fw;
  kernels::conv2d_reference_cpu(in.view(), wf.view(), fb, nullptr, p, folded.view());
  EXPECT_TRUE(testing::equivalent(plain, folded, {1e-5, 1e-5}));
  std::vector<float> bad_w(7), b;
  EXPECT_THROW(fold_batchnorm(bad_w, b, gamma, beta, mean, var), std::invalid_argument);
}

}  // namespace
}  // namespace hoplan::nn
