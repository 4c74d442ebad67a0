// The network's small ops on the CPU against PyTorch's documented results.
#include <gtest/gtest.h>

#include <cmath>

#include "host/tensor/tensor.h"
#include "kernels/activation.h"
#include "kernels/concat.h"
#include "kernels/linear.h"
#include "kernels/pool2d.h"
#include "kernels/upsample2x.h"

namespace hoplan {
namespace {

TEST(Upsample2x, BilinearAlignCornersFalseMatchesPyTorch) {
  // torch.nn.functional.interpolate([[1, 2], [3, 4]], scale_factor=2, mode="bilinear",
  // align_corners=False)
  Tensor in({1, 1, 2, 2}), out({1, 1, 4, 4});
  in.storage() = {1, 2, 3, 4};
  kernels::upsample2x_cpu(in.view(), kernels::UpsampleMode::Bilinear, out.view());
  const std::vector<float> expected{1.00f, 1.25f, 1.75f, 2.00f, 1.50f, 1.75f, 2.25f, 2.50f,
                                    2.50f, 2.75f, 3.25f, 3.50f, 3.00f, 3.25f, 3.75f, 4.00f};
  EXPECT_EQ(out.storage(), expected);
  kernels::upsample2x_cpu(in.view(), kernels::UpsampleMode::Nearest, out.view());
  EXPECT_EQ(out.storage(), (std::vector<float>{1, 1, 2, 2, 1, 1, 2, 2, 3, 3, 4, 4, 3, 3, 4, 4}));
  Tensor wrong({1, 1, 3, 4});
  EXPECT_THROW(kernels::upsample2x_cpu(in.view(), kernels::UpsampleMode::Nearest, wrong.view()), std::invalid_argument);
}

TEST(Pool2d, MaxPoolResNetStemAndGlobalAverage) {
  // ResNet's 3x3 stride 2 pad 1 max pool on 4x4 values 0..15: windows clipped at the
  // border (padding never wins), output 2x2 = {5, 7, 13, 15}.
  Tensor in({1, 1, 4, 4}), out({1, 1, 2, 2});
  for (int i = 0; i < 16; ++i) in.storage()[static_cast<std::size_t>(i)] = static_cast<float>(i) - 20.0f;  // negatives: padding must not win
  kernels::max_pool2d_cpu(in.view(), {3, 2, 1}, out.view());
  EXPECT_EQ(out.storage(), (std::vector<float>{-15, -13, -7, -5}));
  Tensor avg({1, 1, 1, 1});
  kernels::global_avg_pool_cpu(in.view(), avg.view());
  EXPECT_FLOAT_EQ(avg.storage()[0], 7.5f - 20.0f);
  EXPECT_EQ(kernels::max_pool2d_output_shape({1, 64, 112, 112}, {3, 2, 1}), (std::array<int, 4>{1, 64, 56, 56}));
  EXPECT_THROW(kernels::max_pool2d_output_shape({1, 1, 4, 4}, {3, 2, 2}), std::invalid_argument);
}

TEST(Linear, SigmoidAndConcat) {
  Tensor in({2, 3, 1, 1}), w({2, 3, 1, 1}), out({2, 2, 1, 1});
  in.storage() = {1, 2, 3, -1, 0, 1};
  w.storage() = {1, 0, -1, 0.5f, 0.5f, 0.5f};
  const std::vector<float> bias{0.25f, -3.0f};
  kernels::linear_cpu(in.view(), w.view(), bias, false, out.view());
  EXPECT_EQ(out.storage(), (std::vector<float>{-1.75f, 0.0f, -1.75f, -3.0f}));
  kernels::linear_cpu(in.view(), w.view(), bias, true, out.view());
  EXPECT_EQ(out.storage(), (std::vector<float>{0.0f, 0.0f, 0.0f, 0.0f}));
  std::vector<float> x{0.0f, 2.0f, -2.0f};
  kernels::sigmoid_cpu(x, x);
  EXPECT_FLOAT_EQ(x[0], 0.5f);
  EXPECT_NEAR(x[1], 1.0 / (1.0 + std::exp(-2.0)), 1e-7);
  EXPECT_NEAR(x[1] + x[2], 1.0, 1e-7);
  Tensor a({1, 1, 1, 2}, 1.0f), b({1, 2, 1, 2}, 2.0f), c({1, 3, 1, 2});
  kernels::concat_channels_cpu(a.view(), b.view(), c.view());
  EXPECT_EQ(c.storage(), (std::vector<float>{1, 1, 2, 2, 2, 2}));
}

}  // namespace
}  // namespace hoplan
