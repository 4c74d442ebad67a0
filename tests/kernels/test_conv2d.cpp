// conv2d on the CPU: closed-form cases and the GEMM kernel against the direct spec on
// random shapes (strides, padding, dilation, groups, depthwise, fused epilogue).
#include <gtest/gtest.h>

#include "host/tensor/tensor.h"
#include "kernels/conv2d.h"
#include "tests/equivalence/harness.h"

namespace hoplan {
namespace {

using kernels::Conv2dParams;

Tensor random_tensor(testing::Random& r, Shape s, double lo = -1, double hi = 1) {
  Tensor t(s);
  for (float& v : t.storage()) v = static_cast<float>(r.uniform(lo, hi));
  return t;
}

TEST(Conv2d, ClosedFormCases) {
  // A 3x3 all-ones kernel on an all-ones 4x4 image with padding 1 counts neighbours:
  // 4 in the corners, 6 on the edges, 9 inside; bias 0.5 on top; then ReLU of -x.
  Tensor in({1, 1, 4, 4}, 1.0f), w({1, 1, 3, 3}, 1.0f), out({1, 1, 4, 4});
  kernels::Conv2dScratch scratch;
  Conv2dParams p;
  p.pad_h = p.pad_w = 1;
  const std::vector<float> bias{0.5f};
  kernels::conv2d_cpu(in.view(), w.view(), bias, nullptr, p, out.view(), scratch);
  EXPECT_EQ(out.at(0, 0, 0, 0), 4.5f);
  EXPECT_EQ(out.at(0, 0, 0, 1), 6.5f);
  EXPECT_EQ(out.at(0, 0, 2, 2), 9.5f);
  // Stride 2, dilation 2: output (4 + 2 - 2*2 - 1) / 2 + 1 = 1.
  EXPECT_EQ(kernels::conv2d_output_shape({1, 1, 4, 4}, {1, 1, 3, 3}, {2, 2, 1, 1, 2, 2, 1, false}),
            (std::array<int, 4>{1, 1, 1, 1}));
  // Residual and ReLU fused: out = relu(conv + residual).
  Tensor res({1, 1, 4, 4}, -7.0f);
  const kernels::ConstTensorViewF rv = res.view();
  p.relu = true;
  kernels::conv2d_cpu(in.view(), w.view(), {}, &rv, p, out.view(), scratch);
  EXPECT_EQ(out.at(0, 0, 0, 0), 0.0f);   // 4 - 7 < 0
  EXPECT_EQ(out.at(0, 0, 2, 2), 2.0f);   // 9 - 7
  // Bad parameters name the problem.
  Tensor w2({1, 2, 3, 3});
  EXPECT_THROW(kernels::conv2d_cpu(in.view(), w2.view(), {}, nullptr, p, out.view(), scratch), std::invalid_argument);
  Tensor wrong_out({1, 1, 3, 3});
  EXPECT_THROW(kernels::conv2d_cpu(in.view(), w.view(), {}, nullptr, p, wrong_out.view(), scratch), std::invalid_argument);
  const std::vector<float> bad_bias{1.0f, 2.0f};
  EXPECT_THROW(kernels::conv2d_cpu(in.view(), w.view(), bad_bias, nullptr, p, out.view(), scratch), std::invalid_argument);
}

TEST(Conv2d, GemmKernelMatchesDirectSpec) {
  testing::sweep(31, 80, [](testing::Random& r, int) {
    Conv2dParams p;
    const int groups = r.chance(0.3) ? r.integer(2, 4) : 1;
    const bool depthwise = r.chance(0.2);
    const int cin = depthwise ? r.integer(1, 8) : groups * r.integer(1, 4);
    p.groups = depthwise ? cin : groups;
    const int cout = depthwise ? cin : p.groups * r.integer(1, 4);
    const int kh = r.integer(1, 5), kw = r.chance(0.8) ? kh : r.integer(1, 5);
    p.stride_h = r.integer(1, 3);
    p.stride_w = r.chance(0.8) ? p.stride_h : r.integer(1, 3);
    p.pad_h = r.integer(0, 3);
    p.pad_w = r.integer(0, 3);
    p.dilation_h = r.integer(1, 2);
    p.dilation_w = r.integer(1, 2);
    p.relu = r.chance(0.5);
    const Shape in_shape{r.integer(1, 2), cin, r.integer(kh * p.dilation_h, 20), r.integer(kw * p.dilation_w, 20)};
    const Shape w_shape{cout, cin / p.groups, kh, kw};
    const auto out_shape = kernels::conv2d_output_shape(in_shape, w_shape, p);
    const Tensor in = random_tensor(r, in_shape), w = random_tensor(r, w_shape);
    std::vector<float> bias;
    if (r.chance(0.6)) bias = random_tensor(r, {1, 1, 1, cout}).storage();
    const Tensor res = random_tensor(r, out_shape);
    const kernels::ConstTensorViewF rv = res.view();
    const bool with_res = r.chance(0.4);
    Tensor fast(out_shape), ref(out_shape);
    kernels::Conv2dScratch scratch;
    kernels::conv2d_cpu(in.view(), w.view(), bias, with_res ? &rv : nullptr, p, fast.view(), scratch, r.integer(1, 3));
    kernels::conv2d_reference_cpu(in.view(), w.view(), bias, with_res ? &rv : nullptr, p, ref.view());
    // Float GEMM vs double accumulation over at most 4 * 25 terms of magnitude <= 1.
    ASSERT_TRUE(testing::equivalent(ref, fast, {1e-5, 1e-5}));
  });
}

}  // namespace
}  // namespace hoplan
