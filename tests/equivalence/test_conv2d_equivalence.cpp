// conv2d: CPU (kernels/conv2d.cpp) vs GLSL (shaders/conv2d.comp, and conv2d_tiled.comp
// where the output channels are a multiple of 4 without groups).
//
// Tolerance: abs-or-rel 1e-4 (ncnn's fp32 rule is 1e-3). Both sides sum the same
// products in float but in different orders (GEMM blocks vs a sequential loop), and
// GLSL may fuse a*b+c; with K <= 4 * 5 * 5 terms of magnitude <= 1 the accumulated
// rounding stays below ~1e-5, so 1e-4 has a 10x margin.
#include <gtest/gtest.h>

#include "host/ops/conv2d_op.h"
#include "tests/equivalence/harness.h"
#include "tests/support/gl_fixture.h"

namespace hoplan {
namespace {

Tensor random_tensor(testing::Random& r, Shape s) {
  Tensor t(s);
  for (float& v : t.storage()) v = static_cast<float>(r.uniform(-1, 1));
  return t;
}

TEST(Conv2dEquivalence, RandomShapesAndParameters) {
  HOPLAN_REQUIRE_GL(rt);
  ops::Conv2dOp cpu{ops::ComputeDevice()}, gpu{testing::shared_gl_device()};
  testing::sweep(77, 60, [&](testing::Random& r, int) {
    kernels::Conv2dParams p;
    p.groups = r.chance(0.3) ? r.integer(2, 3) : 1;
    // Output channels a multiple of 4 (groups 1) take the register-tiled shader.
    const int cin = p.groups * r.integer(1, 4), cout = p.groups * (r.chance(0.5) ? 4 * r.integer(1, 3) : r.integer(1, 4));
    const int k = r.integer(1, 5);
    p.stride_h = p.stride_w = r.integer(1, 2);
    p.pad_h = p.pad_w = r.integer(0, 2);
    p.dilation_h = p.dilation_w = r.integer(1, 2);
    p.relu = r.chance(0.5);
    p.sigmoid = !p.relu && r.chance(0.4);
    const Shape in_shape{r.integer(1, 2), cin, r.integer(k * 2, 24), r.integer(k * 2, 24)};
    const Tensor in = random_tensor(r, in_shape), w = random_tensor(r, {cout, cin / p.groups, k, k});
    std::vector<float> bias;
    if (r.chance(0.6)) bias = random_tensor(r, {1, 1, 1, cout}).storage();
    Tensor a, b;
    const auto out_shape = kernels::conv2d_output_shape(in_shape, w.shape(), p);
    const Tensor res = random_tensor(r, out_shape);
    const bool with_res = r.chance(0.4);
    cpu.run(in, w, bias, with_res ? &res : nullptr, p, a);
    gpu.run(in, w, bias, with_res ? &res : nullptr, p, b);
    ASSERT_TRUE(testing::equivalent(a, b, {1e-4, 1e-4}));
  });
}

}  // namespace
}  // namespace hoplan
