// The collision-map kernels: CPU (kernels/) vs GLSL (shaders/).
//
// Tolerances:
//   merge_occupancy  exact: max and 1 - x round identically on both devices.
//   place_occupancy  exact: a copy, a compare and a max.
//   footprint        |err| <= 1e-6 relative: counts and their sum are exact integers on
//                    both sides; only the normalisation 1 / sum differs (GLSL division
//                    may be 2.5 ULP off, C++'s is correctly rounded).
//   group_conv       |err| <= 1e-4 absolute for inputs in [0, 1] and kernels summing to
//                    1: the GPU sums K^2 products directly in float (any FMA fusing), the
//                    CPU through float prefix sums (<= ~2e-5 from the exact value).
//   select_points    identical counts, pixels and weights: integer keys on both sides.
#include <gtest/gtest.h>

#include <numbers>

#include "host/ops/collision_ops.h"
#include "host/scene/vehicle.h"
#include "tests/support/collision_random.h"
#include "tests/support/gl_fixture.h"

namespace hoplan {
namespace {

kernels::FootprintSpec pacifica(double res = 0.5) {
  const auto& v = scene::kPacifica;
  return {v.front_length, v.rear_length, v.width, res, 0, kernels::Coverage::AntiAlias4};
}

TEST(CollisionEquivalence, MergeOccupancyExact) {
  HOPLAN_REQUIRE_GL(rt);
  ops::CollisionOps cpu{ops::ComputeDevice()}, gpu{testing::shared_gl_device()};
  testing::sweep(5, 12, [&](testing::Random& r, int) {
    const int steps = r.integer(1, 17), h = r.integer(1, 80), w = r.integer(1, 80);
    const Tensor agent = testing::random_occupancy(r, steps, h, w);
    const Tensor st = testing::random_occupancy(r, 1, h, w);
    const Tensor dr = testing::random_occupancy(r, 1, h, w);
    Tensor a, b;
    cpu.merge(agent, st, dr, a);
    gpu.merge(agent, st, dr, b);
    ASSERT_TRUE(testing::equivalent(a, b, testing::Tolerance::exact()));
  });
}

TEST(CollisionEquivalence, PlaceOccupancyExact) {
  // Random shapes and offsets (inside, across and past the edges), with and without the cut
  // and the tracked boxes; one full-size case: the network's 224 x 224 onto the planner's
  // 280 x 224 collision grid (128 rows down: it reaches 120 m ahead, the raster 56 m), 16 steps.
  HOPLAN_REQUIRE_GL(rt);
  ops::CollisionOps cpu{ops::ComputeDevice()}, gpu{testing::shared_gl_device()};
  testing::sweep(5, 16, [&](testing::Random& r, int i) {
    const bool full = i == 0;
    const int steps = full ? 16 : r.integer(1, 17);
    const int hs = full ? 224 : r.integer(1, 60), ws = full ? 224 : r.integer(1, 60);
    const int h = full ? 280 : r.integer(1, 60), w = full ? 224 : r.integer(1, 60);
    const kernels::GridOffset offset = full ? kernels::GridOffset{128, 0} : kernels::GridOffset{r.integer(-hs - 2, h + 2), r.integer(-ws - 2, w + 2)};
    const float cut = r.chance(0.5) ? 0.0f : static_cast<float>(r.uniform(0.05, 0.95));
    const Tensor occ = testing::random_occupancy(r, steps, hs, ws);
    const Tensor tracked = testing::random_occupancy(r, steps, h, w);
    const bool with_tracked = full || r.chance(0.5);
    Tensor a({1, steps, h, w}), b({1, steps, h, w});
    cpu.place_occupancy(occ, offset, cut, with_tracked ? &tracked : nullptr, a);
    gpu.place_occupancy(occ, offset, cut, with_tracked ? &tracked : nullptr, b);
    SCOPED_TRACE("steps " + std::to_string(steps) + ", " + std::to_string(hs) + "x" + std::to_string(ws) + " onto " + std::to_string(h) +
                 "x" + std::to_string(w) + " at (" + std::to_string(offset.rows) + ", " + std::to_string(offset.cols) + "), cut " +
                 std::to_string(cut) + (with_tracked ? ", tracked" : ""));
    ASSERT_TRUE(testing::equivalent(a, b, testing::Tolerance::exact()));
  });
}

TEST(CollisionEquivalence, FootprintsWithinOneUlpOfNormalisation) {
  HOPLAN_REQUIRE_GL(rt);
  ops::CollisionOps cpu{ops::ComputeDevice()}, gpu{testing::shared_gl_device()};
  testing::sweep(6, 8, [&](testing::Random& r, int) {
    std::vector<double> headings;
    const int steps = r.integer(1, 16);
    for (int t = 0; t < steps; ++t) headings.push_back(r.chance(0.2) ? std::numbers::pi / 2 * r.integer(-2, 2) : r.uniform(-4, 4));
    auto spec = pacifica(r.chance(0.5) ? 0.5 : 0.25);
    spec.coverage = r.chance(0.5) ? kernels::Coverage::AntiAlias4 : kernels::Coverage::AntiAlias2;
    Tensor a, b;
    cpu.footprints(headings, spec, a);
    gpu.footprints(headings, spec, b);
    ASSERT_TRUE(testing::equivalent(a, b, {1e-9, 1e-6}));
  });
}

TEST(CollisionEquivalence, GroupConvRandomShapesAndFullSize) {
  HOPLAN_REQUIRE_GL(rt);
  ops::CollisionOps cpu{ops::ComputeDevice()}, gpu{testing::shared_gl_device()};
  testing::sweep(7, 10, [&](testing::Random& r, int) {
    const int steps = r.integer(1, 4), h = r.integer(1, 70), w = r.integer(1, 70);
    const int k = 2 * r.integer(0, 12) + 1;
    const Tensor in = testing::random_occupancy(r, steps, h, w);
    const Tensor kern = testing::random_kernels(r, steps, k);
    Tensor a, b;
    cpu.group_conv(in, kern, a);
    gpu.group_conv(in, kern, b);
    ASSERT_TRUE(testing::equivalent(a, b, {1e-4, 0.0})) << steps << "x" << h << "x" << w << " k " << k;
  });
  // The real shape: T = 16 footprints of 19 px over 224 x 224.
  testing::Random r(8);
  const Tensor in = testing::random_occupancy(r, 16, 224, 224);
  std::vector<double> headings;
  for (int t = 0; t < 16; ++t) headings.push_back(0.1 * t);
  Tensor kern, a, b;
  cpu.footprints(headings, pacifica(), kern);
  cpu.group_conv(in, kern, a);
  gpu.group_conv(in, kern, b);
  EXPECT_TRUE(testing::equivalent(a, b, {1e-4, 0.0}));
}

TEST(CollisionEquivalence, SelectPointsIdentical) {
  HOPLAN_REQUIRE_GL(rt);
  ops::CollisionOps cpu{ops::ComputeDevice()}, gpu{testing::shared_gl_device()};
  auto same = [](const kernels::PointSelection& a, const kernels::PointSelection& b) {
    ASSERT_EQ(a.counts, b.counts);
    for (int t = 0; t < a.steps; ++t) {
      for (int i = 0; i < a.counts[t]; ++i) {
        const auto& p = a.step(t)[i];
        const auto& q = b.step(t)[i];
        ASSERT_EQ(p.pixel, q.pixel) << "step " << t << " point " << i;
        ASSERT_EQ(p.weight, q.weight);
        ASSERT_EQ(p.position.x, q.position.x);
        ASSERT_EQ(p.position.y, q.position.y);
      }
    }
  };
  testing::sweep(9, 12, [&](testing::Random& r, int) {
    const int steps = r.integer(1, 6);
    const kernels::GridSpec g{r.integer(1, 90), r.integer(1, 90), r.chance(0.5) ? 0.5 : 0.25, 0.0, 0.0};
    // Quantised values make many exact ties, in value and in distance.
    const Tensor map = testing::random_occupancy(r, steps, g.rows, g.cols, true);
    std::vector<kernels::Vec2> anchors;
    for (int t = 0; t < steps; ++t) {
      anchors.push_back(r.chance(0.3) ? g.pixel_center(r.integer(0, g.rows - 1), r.integer(0, g.cols - 1))
                                      : kernels::Vec2{r.uniform(-80, 80), r.uniform(-80, 80)});
    }
    const int count = r.chance(0.2) ? r.integer(0, 256) : 40;
    const float threshold = static_cast<float>(r.uniform(0, 1));
    kernels::PointSelection a, b;
    cpu.select_nearest(map, g, anchors, threshold, count, a);
    gpu.select_nearest(map, g, anchors, threshold, count, b);
    same(a, b);
    cpu.select_top(map, g, count, a);
    gpu.select_top(map, g, count, b);
    same(a, b);
  });
}

}  // namespace
}  // namespace hoplan
