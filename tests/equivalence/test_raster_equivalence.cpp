// raster: CPU kernel (kernels/raster.cpp) vs GLSL (shaders/raster.comp).
//
// Tolerance: EXACT (abs 0, rel 0) in every coverage mode. Both evaluate the same
// integer predicate on the same fixed-point edges (prepared once on the host), and the
// only float operation, value * (count * 2^-2k), is one correctly rounded multiply by
// an exactly representable factor on both sides. The issue asks for 1e-6 in
// anti-aliased mode; exact is what the construction gives, so exact is what is tested.
#include <gtest/gtest.h>

#include "host/features/demo_scene.h"
#include "host/ops/raster_op.h"
#include "tests/support/gl_fixture.h"
#include "tests/support/raster_random.h"

namespace hoplan {
namespace {

using kernels::Coverage;

struct Pair {
  Tensor cpu, gpu;
};

Pair run_both(const kernels::RasterScene& s, const kernels::GridSpec& g, int channels, Coverage cov,
              float initial = 0.0f) {
  const kernels::PreparedRaster p = kernels::prepare_raster(s, g, channels, cov);
  Pair out{Tensor({1, channels, g.rows, g.cols}, initial), Tensor({1, channels, g.rows, g.cols}, initial)};
  kernels::rasterize_cpu(p, out.cpu.view());
  ops::RasterOp op(testing::shared_gl_device());
  op.run_prepared(p, out.gpu);
  return out;
}

class RasterEquivalence : public ::testing::Test {};

TEST_F(RasterEquivalence, RandomScenesAndShapesAllModes) {
  HOPLAN_REQUIRE_GL(rt);
  testing::sweep(42, 60, [&](testing::Random& r, int) {
    const kernels::GridSpec g = testing::random_grid(r, 70);
    const int channels = r.integer(1, 4);
    const kernels::RasterScene s = testing::random_scene(r, g, channels, 16);
    for (Coverage cov : {Coverage::Hard, Coverage::AntiAlias2, Coverage::AntiAlias4}) {
      const float initial = r.chance(0.3) ? 0.4f : 0.0f;
      Pair p = run_both(s, g, channels, cov, initial);
      ASSERT_TRUE(testing::equivalent(p.cpu, p.gpu, testing::Tolerance::exact()))
          << "grid " << g.rows << "x" << g.cols << " samples " << static_cast<int>(cov);
    }
  });
}

TEST_F(RasterEquivalence, BenchmarkSceneFullSize) {
  // The benchmark's realistic scene at the real 6 x 224 x 224 shape.
  HOPLAN_REQUIRE_GL(rt);
  for (std::uint32_t seed : {1u, 2u}) {
    const kernels::RasterScene s = features::make_benchmark_scene(seed);
    for (Coverage cov : {Coverage::Hard, Coverage::AntiAlias2, Coverage::AntiAlias4}) {
      Pair p = run_both(s, kernels::kRasterGrid, features::kRasterChannels, cov);
      EXPECT_TRUE(testing::equivalent(p.cpu, p.gpu, testing::Tolerance::exact())) << "seed " << seed;
      double sum = 0;
      for (float v : p.cpu.storage()) sum += v;
      EXPECT_GT(sum, 1000.0);  // the scene really drew something
    }
  }
}

TEST_F(RasterEquivalence, DemoSceneAndOddGridSizes) {
  HOPLAN_REQUIRE_GL(rt);
  const kernels::RasterScene demo = features::make_demo_scene();
  // Grid sizes that are not multiples of the workgroup size exercise the bounds checks.
  for (auto [rows, cols] : {std::pair{224, 224}, {1, 1}, {17, 33}, {250, 3}, {5, 301}}) {
    const kernels::GridSpec g{rows, cols, 0.5, 1.0, -2.0};
    Pair p = run_both(demo, g, features::kRasterChannels, Coverage::AntiAlias2);
    EXPECT_TRUE(testing::equivalent(p.cpu, p.gpu, testing::Tolerance::exact())) << rows << "x" << cols;
  }
}

}  // namespace
}  // namespace hoplan
