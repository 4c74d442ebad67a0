// conv2d on the CPU: closed-form cases and the GEMM kernel against the direct spec on
// random shapes (strides, padding, dilation, groups, depthwise, fused epilogue), through
// every instruction-set path of the packed GEMM and with weights packed once.
#include <gtest/gtest.h>

#include "host/tensor/tensor.h"
#include "kernels/conv2d.h"
#include "kernels/detail/conv2d_algorithms.h"
#include "kernels/detail/packed_gemm.h"
#include "kernels/upsample2x.h"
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
    p.sigmoid = !p.relu && r.chance(0.4);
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

// conv2d_cpu through every ISA path this CPU has, with the weights packed per call and
// once: within `tol` (absolute and relative) of the spec's `ref`, and the two the same to
// the bit.
void expect_every_isa_matches(const Tensor& in, const Tensor& wt, const std::vector<float>& bias,
                              const kernels::ConstTensorViewF* res, const Conv2dParams& p, int threads, const Tensor& ref,
                              double tol, const char* label) {
  const auto packed = kernels::conv2d_pack_weights(wt.view(), p);
  for (const auto isa : {kernels::detail::Isa::Avx512, kernels::detail::Isa::Avx2, kernels::detail::Isa::Sse2}) {
    try {
      kernels::detail::force_gemm_isa(isa);
    } catch (const std::invalid_argument&) {
      continue;  // this CPU lacks it
    }
    Tensor fast(ref.shape(), 7.0f), prepacked(ref.shape(), -7.0f);
    kernels::Conv2dScratch scratch;
    kernels::conv2d_cpu(in.view(), wt.view(), bias, res, p, fast.view(), scratch, threads);
    kernels::conv2d_cpu(in.view(), wt.view(), bias, res, p, prepacked.view(), scratch, threads, &packed);
    EXPECT_TRUE(testing::equivalent(ref, fast, {tol, tol})) << kernels::detail::isa_name(isa) << label;
    EXPECT_EQ(fast.storage(), prepacked.storage()) << "pre-packed weights change the result";
  }
  kernels::detail::force_gemm_isa(kernels::detail::gemm_isa_best());
}

// Shapes around the packed GEMM's blocking: output channels across the 14-row tile,
// pixels across the 32-pixel panel and the 8-panel block, depth across 256-deep blocks,
// strided and dilated patches; every ISA path this CPU has, pre-packed weights or not.
// `wide`: rows of 48..110 output pixels, 8..32 output channels per group, stride 1 along
// rows: the direct kernel's shapes (interior and edge segments, partial last segment).
void packed_sweep(std::uint32_t seed, int cases, bool wide) {
  testing::sweep(seed, cases, [wide](testing::Random& r, int) {
    Conv2dParams p;
    p.groups = r.chance(0.2) ? 2 : 1;
    const int cin = p.groups * r.integer(1, wide ? 12 : 40), cout = p.groups * r.integer(8, wide ? 32 : 45);
    const int kh = r.chance(0.3) ? 1 : r.integer(2, 4), kw = r.chance(0.8) ? kh : r.integer(1, 4);
    p.stride_h = r.integer(1, 2);
    p.stride_w = wide ? 1 : r.chance(0.8) ? p.stride_h : r.integer(1, 3);
    p.pad_h = r.integer(0, kh / 2 + 1);
    p.pad_w = r.integer(0, kw / 2 + 1);
    p.dilation_h = p.dilation_w = r.chance(0.8) ? 1 : 2;
    p.relu = r.chance(0.5);
    p.sigmoid = !p.relu && r.chance(0.4);
    const int h = r.integer(kh * p.dilation_h, wide ? 8 : 40);
    const int w = wide ? r.integer(48 + (kw - 1) * p.dilation_w, 110) : r.integer(kw * p.dilation_w, 40);
    const Shape in_shape{r.integer(1, 2), cin, h, w}, w_shape{cout, cin / p.groups, kh, kw};
    const auto out_shape = kernels::conv2d_output_shape(in_shape, w_shape, p);
    const Tensor in = random_tensor(r, in_shape), wt = random_tensor(r, w_shape, -0.3, 0.3);
    const std::vector<float> bias = random_tensor(r, {1, 1, 1, cout}).storage();
    const Tensor res = random_tensor(r, out_shape);
    const kernels::ConstTensorViewF rv = res.view();
    const bool with_res = r.chance(0.5);
    Tensor ref(out_shape);
    kernels::conv2d_reference_cpu(in.view(), wt.view(), bias, with_res ? &rv : nullptr, p, ref.view());
    kernels::detail::allow_winograd(false);  // 3x3 layers here test the other algorithms (Winograd: below)
    // Float accumulation of up to 40 * 16 products of magnitude <= 0.3 vs double.
    expect_every_isa_matches(in, wt, bias, with_res ? &rv : nullptr, p, r.integer(1, 3), ref, 2e-5, "");
    kernels::detail::allow_winograd(true);
  });
}

TEST(Conv2d, PackedGemmMatchesDirectSpecAcrossBlocking) { packed_sweep(47, 60, false); }
TEST(Conv2d, DirectKernelMatchesDirectSpecOnWideRows) { packed_sweep(53, 60, true); }

// 3x3 stride-1 layers on the Winograd kernel (>= 64 input channels), F(2x2) and F(4x4) in
// turn: output channels on both register tiles (<= 32: 8 x 48, else 14 x 32) and across
// their panels, depth across the 256-deep blocks, sizes that cut the last tiles at the
// right and bottom, padding 0..2, blocks across tile rows and a partial last block; every
// ISA path, pre-packed weights or not.
TEST(Conv2d, WinogradMatchesDirectSpec) {
  testing::sweep(61, 60, [](testing::Random& r, int i) {
    const int m = i % 2 == 0 ? 2 : 4;
    Conv2dParams p;
    p.pad_h = r.integer(0, 2);
    p.pad_w = r.chance(0.8) ? p.pad_h : r.integer(0, 2);
    p.relu = r.chance(0.5);
    p.sigmoid = !p.relu && r.chance(0.3);
    const int cin = i < 2 ? 300 : r.integer(64, 100), cout = r.chance(0.5) ? r.integer(8, 32) : r.integer(33, 60);
    int h = 0, w = 0;
    for (bool taken = false; !taken;) {  // a shape the kernel takes at this tile size
      h = r.integer(3, 40);
      w = r.integer(3, 48);
      const auto o = kernels::conv2d_output_shape({1, cin, h, w}, {cout, cin, 3, 3}, p);
      taken = kernels::detail::winograd_tile(o[2], o[3], cout) == m;
    }
    const Shape in_shape{r.integer(1, 2), cin, h, w}, w_shape{cout, cin, 3, 3};
    ASSERT_TRUE(kernels::detail::has_winograd_form(w_shape, p));
    const auto out_shape = kernels::conv2d_output_shape(in_shape, w_shape, p);
    const Tensor in = random_tensor(r, in_shape), wt = random_tensor(r, w_shape, -0.3, 0.3);
    std::vector<float> bias;
    if (r.chance(0.7)) bias = random_tensor(r, {1, 1, 1, cout}).storage();
    const Tensor res = random_tensor(r, out_shape);
    const kernels::ConstTensorViewF rv = res.view();
    const bool with_res = r.chance(0.5);
    Tensor ref(out_shape);
    kernels::conv2d_reference_cpu(in.view(), wt.view(), bias, with_res ? &rv : nullptr, p, ref.view());
    // Up to 300 * 9 products of magnitude <= 0.3 in float against double, outputs up to
    // ~10. F(2x2)'s transforms add a few roundings of sums up to 4x the inputs; F(4x4)'s
    // coefficients (up to 8 and 1/24) ~1e-5 of the output's scale (numpy: 1.6e-5 at 256
    // channels).
    expect_every_isa_matches(in, wt, bias, with_res ? &rv : nullptr, p, r.integer(1, 3), ref, m == 2 ? 5e-5 : 2e-4,
                             m == 2 ? " F(2x2)" : " F(4x4)");
  });
  // Which tile size a layer takes: ResNet's 56 and 28 px layers F(4x4), 14 px F(2x2) (its
  // 4x4 tiles would fill half a register tile), 7 px none; nor a shallow layer.
  EXPECT_EQ(kernels::detail::winograd_tile(56, 56, 64), 4);
  EXPECT_EQ(kernels::detail::winograd_tile(28, 28, 128), 4);
  EXPECT_EQ(kernels::detail::winograd_tile(14, 14, 256), 2);
  EXPECT_EQ(kernels::detail::winograd_tile(7, 7, 512), 0);
  EXPECT_EQ(kernels::detail::winograd_tile(4, 4, 64), 0);
  EXPECT_FALSE(kernels::detail::has_winograd_form({32, 32, 3, 3}, Conv2dParams{1, 1, 1, 1}));
  EXPECT_TRUE(kernels::detail::has_winograd_form({32, 64, 3, 3}, Conv2dParams{1, 1, 1, 1}));
}

TEST(Conv2d, PackedWeightsOfAnotherShapeAreRefused) {
  const Tensor in({1, 8, 6, 6}, 1.0f), w({8, 8, 3, 3}, 1.0f), other({8, 8, 1, 1}, 1.0f);
  Tensor out({1, 8, 4, 4});
  const auto packed = kernels::conv2d_pack_weights(other.view(), {});
  kernels::Conv2dScratch scratch;
  EXPECT_THROW(kernels::conv2d_cpu(in.view(), w.view(), {}, nullptr, {}, out.view(), scratch, 1, &packed),
               std::invalid_argument);
}

// conv -> 1x1 tail against the two reference convolutions: wide rows (fused in the
// direct kernel) and others (unfused fallback), with and without pre-packed weights.
TEST(Conv2d, TailMatchesTwoReferenceConvolutions) {
  testing::sweep(59, 40, [](testing::Random& r, int) {
    Conv2dParams p;
    p.pad_h = p.pad_w = 1;
    p.relu = true;
    const bool wide = r.chance(0.6);
    const int cin = r.integer(1, 12), mid = r.integer(wide ? 8 : 2, 32), c2 = r.integer(wide ? 8 : 1, 20);
    const Shape in_shape{r.integer(1, 2), cin, r.integer(3, 6), wide ? r.integer(48, 100) : r.integer(3, 40)};
    const Tensor in = random_tensor(r, in_shape), w = random_tensor(r, {mid, cin, 3, 3}, -0.3, 0.3);
    const Tensor w2 = random_tensor(r, {c2, mid, 1, 1}, -0.3, 0.3);
    const std::vector<float> b = random_tensor(r, {1, 1, 1, mid}).storage(), b2 = random_tensor(r, {1, 1, 1, c2}).storage();
    kernels::Conv2dParams tp;
    tp.sigmoid = r.chance(0.7);
    const auto mid_shape = kernels::conv2d_output_shape(in_shape, w.shape(), p);
    Tensor ref_mid(mid_shape), ref({mid_shape[0], c2, mid_shape[2], mid_shape[3]});
    kernels::conv2d_reference_cpu(in.view(), w.view(), b, nullptr, p, ref_mid.view());
    kernels::conv2d_reference_cpu(ref_mid.view(), w2.view(), b2, nullptr, tp, ref.view());
    const auto packed = kernels::conv2d_pack_weights(w.view(), p);
    const auto packed2 = kernels::conv2d_pack_weights(w2.view(), tp);
    for (bool prepacked : {false, true}) {
      Tensor got(ref.shape(), 9.0f);
      kernels::Conv2dTailScratch scratch;
      const kernels::Conv2dTail tail{w2.view(), b2, tp, prepacked ? &packed2 : nullptr};
      kernels::conv2d_with_tail_cpu(in.view(), w.view(), b, p, tail, got.view(), scratch, r.integer(1, 3),
                                    prepacked ? &packed : nullptr);
      ASSERT_TRUE(testing::equivalent(ref, got, {2e-5, 2e-5})) << (wide ? "fused" : "unfused");
    }
  });
  Tensor in({1, 2, 4, 50}, 1.0f), w({8, 2, 3, 3}, 1.0f), w2({4, 16, 1, 1}, 1.0f), out({1, 4, 4, 50});
  kernels::Conv2dTailScratch scratch;
  Conv2dParams p;
  p.pad_h = p.pad_w = 1;
  EXPECT_THROW(kernels::conv2d_with_tail_cpu(in.view(), w.view(), {}, p, {w2.view(), {}, {}, nullptr}, out.view(), scratch),
               std::invalid_argument);  // the tail takes 16 channels, the convolution gives 8
}

// conv2d_upsampled_cpu makes the upsampled rows as the direct kernel reads them: its
// output must be the upsample, then the convolution (with or without its 1x1 tail), to the
// bit, on the fused shapes (8..32 output channels, rows of >= 48 pixels, any kernel size,
// padding, dilation, vertical stride) and on the fallback's (more output channels, stride
// 2 along rows, narrow rows).
TEST(Conv2d, UpsampledInputIsTheUpsampleThenTheConvolutionToTheBit) {
  int fused_cases = 0;
  testing::sweep(61, 80, [&](testing::Random& r, int) {
    Conv2dParams p;
    const bool fused_shape = r.chance(0.75);
    const int cin = r.integer(1, 40), cout = fused_shape ? r.integer(8, 32) : r.integer(33, 45);
    const int kh = r.integer(1, 4), kw = r.chance(0.8) ? kh : r.integer(1, 4);
    p.stride_h = r.integer(1, 2);
    p.stride_w = fused_shape || r.chance(0.5) ? 1 : 2;
    p.pad_h = r.integer(0, kh / 2 + 1);
    p.pad_w = r.integer(0, kw / 2 + 1);
    p.dilation_h = r.chance(0.8) ? 1 : 2;
    p.dilation_w = r.chance(0.8) ? 1 : 2;
    p.relu = r.chance(0.6);
    const int h_in = r.integer((kh * p.dilation_h + 1) / 2, 9);
    const int w_in = r.chance(0.85) ? r.integer(24 + kw * p.dilation_w, 60) : r.integer((kw * p.dilation_w + 1) / 2, 20);
    const Shape in_shape{r.integer(1, 2), cin, h_in, w_in}, up_shape{in_shape[0], cin, 2 * h_in, 2 * w_in};
    const Shape w_shape{cout, cin, kh, kw};
    const auto mid_shape = kernels::conv2d_output_shape(up_shape, w_shape, p);
    fused_cases += fused_shape && mid_shape[3] >= 48;
    const Tensor in = random_tensor(r, in_shape), wt = random_tensor(r, w_shape, -0.3, 0.3);
    const std::vector<float> bias = random_tensor(r, {1, 1, 1, cout}).storage();
    const bool with_tail = r.chance(0.5);
    const int c2 = r.integer(8, 20);
    const Tensor w2 = random_tensor(r, {c2, cout, 1, 1}, -0.3, 0.3);
    const std::vector<float> b2 = random_tensor(r, {1, 1, 1, c2}).storage();
    Conv2dParams tp;
    tp.sigmoid = r.chance(0.7);
    const kernels::Conv2dTail tail{w2.view(), b2, tp, nullptr};
    const Shape out_shape = with_tail ? Shape{mid_shape[0], c2, mid_shape[2], mid_shape[3]} : mid_shape;
    const int threads = r.integer(1, 3);
    Tensor upsampled(up_shape), want(out_shape);
    kernels::upsample2x_cpu(in.view(), kernels::UpsampleMode::Bilinear, upsampled.view(), threads);
    kernels::Conv2dTailScratch scratch_want;
    if (with_tail) kernels::conv2d_with_tail_cpu(upsampled.view(), wt.view(), bias, p, tail, want.view(), scratch_want, threads);
    else kernels::conv2d_cpu(upsampled.view(), wt.view(), bias, nullptr, p, want.view(), scratch_want.first, threads);
    kernels::Conv2dTailScratch scratch;
    const auto packed = kernels::conv2d_pack_weights(wt.view(), p);
    for (int round = 0; round < 2; ++round) {  // scratch reused: a warm window must not leak rows
      Tensor got(out_shape, 9.0f);
      kernels::conv2d_upsampled_cpu(in.view(), wt.view(), bias, p, with_tail ? &tail : nullptr, got.view(), scratch,
                                    threads, round ? &packed : nullptr);
      ASSERT_EQ(got.storage(), want.storage()) << (with_tail ? "with tail, " : "") << "round " << round;
    }
  });
  EXPECT_GE(fused_cases, 40);
  Tensor in({1, 2, 2, 25}, 1.0f), w({8, 2, 3, 3}, 1.0f), w2({4, 16, 1, 1}, 1.0f), out({1, 4, 4, 50});
  kernels::Conv2dTailScratch scratch;
  Conv2dParams p;
  p.pad_h = p.pad_w = 1;
  const kernels::Conv2dTail tail{w2.view(), {}, {}, nullptr};
  EXPECT_THROW(kernels::conv2d_upsampled_cpu(in.view(), w.view(), {}, p, &tail, out.view(), scratch),
               std::invalid_argument);  // the tail takes 16 channels, the convolution gives 8
}

}  // namespace
}  // namespace hoplan
