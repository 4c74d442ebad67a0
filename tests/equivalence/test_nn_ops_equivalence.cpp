// The network's small ops: CPU (kernels/) vs GLSL (shaders/).
// Tolerances: max pool, nearest upsampling and concatenation are exact (they move
// values); bilinear upsampling abs-or-rel 1e-6 (same expression, GLSL may fuse the
// multiply-add); linear abs-or-rel 1e-4 (float sums of up to 512 products in a
// different order); global average 1e-5 relative (tree vs sequential sum); sigmoid
// 1e-6 (GLSL's exp is within 3 ULP).
#include <gtest/gtest.h>

#include "host/ops/nn_ops.h"
#include "tests/equivalence/harness.h"
#include "tests/support/gl_fixture.h"

namespace hoplan {
namespace {

Tensor random_tensor(testing::Random& r, Shape s, double scale = 1.0) {
  Tensor t(s);
  for (float& v : t.storage()) v = static_cast<float>(r.uniform(-scale, scale));
  return t;
}

// One test per op, each its own sweep of random shapes (seeds 55.., 15 shapes), so the
// first failure does not hide the others.
struct Ops {
  ops::NnOps cpu{ops::ComputeDevice()}, gpu{testing::shared_gl_device()};
};
Shape random_shape(testing::Random& r) { return {r.integer(1, 2), r.integer(1, 6), r.integer(1, 30), r.integer(1, 30)}; }

TEST(NnOpsEquivalence, MaxPool2d) {
  HOPLAN_REQUIRE_GL(rt);
  Ops o;
  testing::sweep(55, 15, [&](testing::Random& r, int) {
    const Shape s = random_shape(r);
    const Tensor in = random_tensor(r, s, 4.0);
    kernels::Pool2dParams p{r.integer(1, 3), r.integer(1, 2), 0};
    p.pad = r.integer(0, p.kernel / 2);
    if (s[2] + 2 * p.pad < p.kernel || s[3] + 2 * p.pad < p.kernel) return;
    Tensor a, b;
    o.cpu.max_pool2d(in, p, a);
    o.gpu.max_pool2d(in, p, b);
    ASSERT_TRUE(testing::equivalent(a, b, testing::Tolerance::exact()));
  });
}

TEST(NnOpsEquivalence, GlobalAvgPool) {
  HOPLAN_REQUIRE_GL(rt);
  Ops o;
  testing::sweep(56, 15, [&](testing::Random& r, int) {
    const Tensor in = random_tensor(r, random_shape(r), 4.0);
    Tensor a, b;
    o.cpu.global_avg_pool(in, a);
    o.gpu.global_avg_pool(in, b);
    ASSERT_TRUE(testing::equivalent(a, b, {1e-6, 1e-5}));
  });
}

TEST(NnOpsEquivalence, Upsample2xNearestAndBilinear) {
  HOPLAN_REQUIRE_GL(rt);
  Ops o;
  testing::sweep(57, 15, [&](testing::Random& r, int) {
    const Tensor in = random_tensor(r, random_shape(r), 4.0);
    for (auto mode : {kernels::UpsampleMode::Nearest, kernels::UpsampleMode::Bilinear}) {
      Tensor a, b;
      o.cpu.upsample2x(in, mode, a);
      o.gpu.upsample2x(in, mode, b);
      ASSERT_TRUE(testing::equivalent(a, b, mode == kernels::UpsampleMode::Nearest ? testing::Tolerance::exact()
                                                                                   : testing::Tolerance{1e-6, 1e-6}))
          << (mode == kernels::UpsampleMode::Nearest ? "nearest" : "bilinear");
    }
  });
}

TEST(NnOpsEquivalence, Linear) {
  HOPLAN_REQUIRE_GL(rt);
  Ops o;
  testing::sweep(58, 15, [&](testing::Random& r, int) {
    const Shape s = random_shape(r);
    const Tensor in = random_tensor(r, s, 4.0);
    const int features = s[1] * s[2] * s[3], outputs = r.integer(1, 40);
    const Tensor w = random_tensor(r, {outputs, features, 1, 1}, 0.1);
    std::vector<float> bias;
    if (r.chance(0.5)) bias = random_tensor(r, {1, 1, 1, outputs}).storage();
    const bool relu = r.chance(0.5);
    Tensor a, b;
    o.cpu.linear(in, w, bias, relu, a);
    o.gpu.linear(in, w, bias, relu, b);
    ASSERT_TRUE(testing::equivalent(a, b, {1e-4, 1e-4}));
  });
}

TEST(NnOpsEquivalence, Sigmoid) {
  HOPLAN_REQUIRE_GL(rt);
  Ops o;
  testing::sweep(59, 15, [&](testing::Random& r, int) {
    const Tensor in = random_tensor(r, random_shape(r), 4.0);
    Tensor sa = in, sb = in;
    o.cpu.sigmoid(sa);
    o.gpu.sigmoid(sb);
    ASSERT_TRUE(testing::equivalent(sa, sb, {1e-6, 1e-6}));
  });
}

TEST(NnOpsEquivalence, ConcatChannels) {
  HOPLAN_REQUIRE_GL(rt);
  Ops o;
  testing::sweep(60, 15, [&](testing::Random& r, int) {
    const Shape s = random_shape(r);
    const Tensor in = random_tensor(r, s, 4.0);
    const Tensor other = random_tensor(r, {s[0], r.integer(1, 4), s[2], s[3]});
    Tensor a, b;
    o.cpu.concat_channels(in, other, a);
    o.gpu.concat_channels(in, other, b);
    ASSERT_TRUE(testing::equivalent(a, b, testing::Tolerance::exact()));
  });
}

}  // namespace
}  // namespace hoplan
