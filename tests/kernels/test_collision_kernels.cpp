// The collision-map kernels on the CPU: closed-form answers and the fast group
// convolution against the direct one.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <numbers>

#include "host/scene/vehicle.h"
#include "host/tensor/tensor.h"
#include "kernels/footprint.h"
#include "kernels/group_conv.h"
#include "kernels/merge_occupancy.h"
#include "kernels/place_occupancy.h"
#include "kernels/select_points.h"
#include "tests/support/collision_random.h"

namespace hoplan {
namespace {

kernels::FootprintSpec pacifica(double res = 0.5) {
  const auto& v = scene::kPacifica;
  return {v.front_length, v.rear_length, v.width, res, 0, kernels::Coverage::AntiAlias4};
}

Tensor footprints(std::vector<double> headings, const kernels::FootprintSpec& spec) {
  const auto p = kernels::prepare_footprints(headings, spec);
  Tensor out({1, static_cast<int>(headings.size()), p.grid.rows, p.grid.cols});
  kernels::footprint_cpu(p, out.view());
  return out;
}

TEST(MergeOccupancy, MaxOfAgentStaticAndOffRoad) {
  Tensor agent({1, 2, 1, 3}), st({1, 1, 1, 3}), drivable({1, 1, 1, 3}), out({1, 2, 1, 3});
  agent.storage() = {0.2f, 0.0f, 0.9f, 0.0f, 0.6f, 0.1f};
  st.storage() = {0.0f, 0.5f, 0.0f};
  drivable.storage() = {1.0f, 1.0f, 0.25f};
  kernels::merge_occupancy_cpu(agent.view(), st.view(), drivable.view(), out.view());
  EXPECT_EQ(out.storage(), (std::vector<float>{0.2f, 0.5f, 0.9f, 0.0f, 0.6f, 0.75f}));
  Tensor wrong({1, 1, 1, 4});
  EXPECT_THROW(kernels::merge_occupancy_cpu(agent.view(), wrong.view(), drivable.view(), out.view()),
               std::invalid_argument);
}

TEST(PlaceOccupancy, ShiftedCutAndMaxedWithTracked) {
  // A 2 x 2 occupancy on a 3 x 3 grid at offset (1, 1): source (r, c) lands at (r + 1, c + 1).
  Tensor occ({1, 1, 2, 2}), out({1, 1, 3, 3}), tracked({1, 1, 3, 3}, 0.0f);
  occ.storage() = {0.1f, 0.4f, 0.5f, 0.9f};
  kernels::place_occupancy_cpu(occ.view(), {1, 1}, 0.0f, nullptr, out.view());
  EXPECT_EQ(out.storage(), (std::vector<float>{0, 0, 0, 0, 0.1f, 0.4f, 0, 0.5f, 0.9f}));
  // Cut at 0.45: the values at or over it become 1, the rest (and the unseen zeros) 0.
  kernels::place_occupancy_cpu(occ.view(), {1, 1}, 0.45f, nullptr, out.view());
  EXPECT_EQ(out.storage(), (std::vector<float>{0, 0, 0, 0, 0, 0, 0, 1, 1}));
  // The tracked boxes are max-combined after the cut.
  tracked.at(0, 0, 0, 0) = 0.25f;
  tracked.at(0, 0, 1, 1) = 0.75f;
  const kernels::ConstTensorViewF tv = std::as_const(tracked).view();
  kernels::place_occupancy_cpu(occ.view(), {1, 1}, 0.45f, &tv, out.view());
  EXPECT_EQ(out.storage(), (std::vector<float>{0.25f, 0, 0, 0, 0.75f, 0, 0, 1, 1}));
  // Off the grid: a negative offset drops the first source rows and columns; one beyond
  // the grid leaves it empty.
  kernels::place_occupancy_cpu(occ.view(), {-1, -1}, 0.0f, nullptr, out.view());
  EXPECT_EQ(out.storage(), (std::vector<float>{0.9f, 0, 0, 0, 0, 0, 0, 0, 0}));
  kernels::place_occupancy_cpu(occ.view(), {3, 0}, 0.0f, nullptr, out.view());
  EXPECT_EQ(out.storage(), std::vector<float>(9, 0.0f));
  // The grids' offset in pixels, and what is refused.
  const kernels::GridSpec a{4, 4, 0.5, 0.0, 0.0}, b{8, 8, 0.5, 1.0, -0.5};
  const kernels::GridOffset o = kernels::grid_offset(a, b);
  EXPECT_EQ(o.rows, 4);  // b's top edge (x = 3 m) lies 2 m = 4 px above a's (1 m)
  EXPECT_EQ(o.cols, 1);  // its left edge (y = 1.5 m) 0.5 m = 1 px beyond a's (1 m)
  kernels::GridSpec off = b;
  off.center_x += 0.1;
  EXPECT_THROW(kernels::grid_offset(a, off), std::invalid_argument);
  off = b;
  off.resolution = 0.25;
  EXPECT_THROW(kernels::grid_offset(a, off), std::invalid_argument);
  Tensor wrong({1, 2, 3, 3});
  EXPECT_THROW(kernels::place_occupancy_cpu(occ.view(), {0, 0}, 0.0f, nullptr, wrong.view()), std::invalid_argument);
  EXPECT_THROW(kernels::place_occupancy_cpu(occ.view(), {0, 0}, -1.0f, nullptr, out.view()), std::invalid_argument);
}

TEST(Footprint, PacificaSizeSumAndPlacement) {
  const auto spec = pacifica();
  EXPECT_EQ(kernels::footprint_size(spec), 19);  // docs/conventions.md: 19 px at 0.5 m/px
  EXPECT_EQ(kernels::footprint_size(pacifica(0.25)), 35);
  const Tensor w = footprints({0.0, std::numbers::pi / 2, 0.7, -2.5}, spec);
  const int k = 19, c = 9;
  for (int t = 0; t < 4; ++t) {
    double sum = 0, cx = 0, cy = 0;
    for (int r = 0; r < k; ++r) {
      for (int col = 0; col < k; ++col) {
        const double v = w.at(0, t, r, col);
        EXPECT_GE(v, 0.0);
        sum += v;
        // pixel centre in metres relative to the rear axle (grid.h's transform)
        cx += v * (c - r) * 0.5;
        cy += v * (c - col) * 0.5;
      }
    }
    EXPECT_NEAR(sum, 1.0, 1e-6);
    // The centroid is the box centre: 1.461 m ahead of the rear axle along the heading.
    const double psi = std::vector<double>{0.0, std::numbers::pi / 2, 0.7, -2.5}[static_cast<std::size_t>(t)];
    EXPECT_NEAR(cx, 1.461 * std::cos(psi), 0.05) << "t " << t;
    EXPECT_NEAR(cy, 1.461 * std::sin(psi), 0.05) << "t " << t;
  }
  // Heading 0: forward is up. Covered from 4.049 m ahead (row 9 - 8.1) to 1.127 m behind.
  EXPECT_GT(w.at(0, 0, c - 8, c), 0.0f);
  EXPECT_EQ(w.at(0, 0, c - 9, c), 0.0f);
  EXPECT_GT(w.at(0, 0, c + 2, c), 0.0f);
  EXPECT_EQ(w.at(0, 0, c + 3, c), 0.0f);
  // Heading pi/2: the car points left (-column).
  EXPECT_GT(w.at(0, 1, c, c - 8), 0.0f);
  EXPECT_EQ(w.at(0, 1, c, c + 3), 0.0f);
  EXPECT_THROW(footprints({NAN}, spec), kernels::RasterInputError);
  auto even = spec;
  even.size = 18;
  EXPECT_THROW(footprints({0.0}, even), kernels::RasterInputError);
}

TEST(GroupConv, FootprintInsideABlockGivesOneFarAwayZero) {
  // A footprint wholly inside an occupied block overlaps it fully: 1.0. Far away: 0.
  Tensor occ({1, 3, 64, 64}, 0.0f);
  for (int t = 0; t < 3; ++t)
    for (int y = 10; y < 40; ++y)
      for (int x = 10; x < 40; ++x) occ.at(0, t, y, x) = 1.0f;
  const Tensor w = footprints({0.0, 1.0, -2.0}, pacifica());
  Tensor out({1, 3, 64, 64});
  kernels::group_conv_cpu(occ.view(), w.view(), out.view());
  for (int t = 0; t < 3; ++t) {
    EXPECT_NEAR(out.at(0, t, 25, 25), 1.0f, 1e-5) << t;
    EXPECT_EQ(out.at(0, t, 60, 60), 0.0f) << t;
    EXPECT_GT(out.at(0, t, 25, 40), 0.0f);  // straddling the block's edge: partly
    EXPECT_LT(out.at(0, t, 25, 40), 1.0f);
  }
  // A half plane (columns < 32 occupied) at heading 0, ego axle on column 32's centre:
  // the car (2.297 m wide, centred on the axle) has exactly half its width on it.
  Tensor half({1, 1, 64, 64}, 0.0f);
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 32; ++x) half.at(0, 0, y, x) = 1.0f;
  Tensor out1({1, 1, 64, 64});
  kernels::group_conv_cpu(half.view(), footprints({0.0}, pacifica()).view(), out1.view());
  // Column 32's centre is 0.25 m right of the boundary: overlap (1.1485 - 0.25) / 2.297.
  EXPECT_NEAR(out1.at(0, 0, 30, 32), (1.1485 - 0.25) / 2.297, 0.03);
}

TEST(GroupConv, FastMatchesDirect) {
  // One scratch across the sweep's changing shapes and step counts: a reused buffer must
  // give the same bits as fresh ones.
  kernels::GroupConvScratch scratch;
  testing::sweep(99, 25, [&scratch](testing::Random& r, int) {
    const int steps = r.integer(1, 5), h = r.integer(1, 50), w = r.integer(1, 50);
    const int k = 2 * r.integer(0, 10) + 1;
    const Tensor in = testing::random_occupancy(r, steps, h, w);
    const Tensor kern = r.chance(0.5) ? testing::random_kernels(r, steps, k) : [&] {
      std::vector<double> headings;
      for (int s = 0; s < steps; ++s) headings.push_back(r.uniform(-4, 4));
      auto spec = pacifica();
      spec.size = std::max(k, 19);
      return footprints(headings, spec);
    }();
    Tensor fast(in.shape()), direct(in.shape());
    kernels::group_conv_direct_cpu(in.view(), kern.view(), direct.view());
    const int threads = r.integer(1, 3);
    kernels::group_conv_cpu(in.view(), kern.view(), fast.view(), threads);
    Tensor reused(in.shape());
    kernels::group_conv_cpu(in.view(), kern.view(), reused.view(), threads, &scratch);
    ASSERT_EQ(0, std::memcmp(fast.data(), reused.data(), fast.size() * sizeof(float)));
    // Inputs in [0, 1] and kernels summing to 1: outputs in [0, 1]; the prefix-sum runs
    // add at most ~1e-7 * row length per kernel row.
    ASSERT_TRUE(testing::equivalent(direct, fast, {2e-5, 0.0}));
  });
  Tensor in({1, 2, 5, 5}), bad_k({1, 2, 4, 4}), out({1, 2, 5, 5});
  EXPECT_THROW(kernels::group_conv_cpu(in.view(), bad_k.view(), out.view()), std::invalid_argument);
}

TEST(SelectPoints, NearestAboveThresholdWithIndexTies) {
  const kernels::GridSpec g{5, 5, 1.0, 0.0, 0.0};  // pixel (r, c) centre: x = 2 - r, y = 2 - c
  Tensor map({1, 1, 5, 5}, 0.0f);
  map.at(0, 0, 0, 0) = 0.9f;
  map.at(0, 0, 2, 1) = 0.5f;  // distance 1 from the centre pixel (2, 2)
  map.at(0, 0, 2, 3) = 0.5f;  // distance 1: a tie, broken by index (13 > 11)
  map.at(0, 0, 4, 4) = 0.2f;  // below the threshold
  kernels::PointSelection sel;
  const std::vector<kernels::Vec2> anchor{g.pixel_center(2, 2)};
  kernels::select_nearest_cpu(map.view(), g, anchor, 0.3f, 2, sel);
  ASSERT_EQ(sel.counts[0], 2);
  EXPECT_EQ(sel.step(0)[0].pixel, 11);
  EXPECT_EQ(sel.step(0)[1].pixel, 13);
  EXPECT_DOUBLE_EQ(sel.step(0)[0].position.x, 0.0);
  EXPECT_DOUBLE_EQ(sel.step(0)[0].position.y, 1.0);
  EXPECT_FLOAT_EQ(sel.step(0)[0].weight, 0.5f);
  kernels::select_nearest_cpu(map.view(), g, anchor, 0.3f, 10, sel);  // fewer candidates than asked
  ASSERT_EQ(sel.counts[0], 3);
  EXPECT_EQ(sel.step(0)[2].pixel, 0);
  kernels::select_nearest_cpu(map.view(), g, anchor, 0.95f, 10, sel);  // none
  EXPECT_EQ(sel.counts[0], 0);
}

TEST(SelectPoints, TopValuesWithIndexTiesAndBadInput) {
  const kernels::GridSpec g{4, 4, 0.25, 0.0, 0.0};
  Tensor map({1, 2, 4, 4}, 0.1f);
  map.at(0, 0, 3, 3) = 0.8f;
  map.at(0, 0, 1, 2) = 0.8f;
  map.at(0, 0, 0, 1) = 0.5f;
  map.at(0, 1, 2, 2) = -0.5f;  // negative values order correctly too
  kernels::PointSelection sel;
  kernels::select_top_cpu(map.view(), g, 3, sel);
  ASSERT_EQ(sel.counts[0], 3);
  EXPECT_EQ(sel.step(0)[0].pixel, 6);   // 0.8 at index 6 before 0.8 at index 15
  EXPECT_EQ(sel.step(0)[1].pixel, 15);
  EXPECT_EQ(sel.step(0)[2].pixel, 1);
  EXPECT_EQ(sel.step(1)[0].pixel, 0);   // all 0.1 but one: index order
  EXPECT_EQ(sel.step(1)[2].pixel, 2);
  EXPECT_LT(kernels::top_key(0.5f, 0), kernels::top_key(-0.5f, 0));
  map.at(0, 1, 1, 1) = NAN;
  try {
    kernels::select_top_cpu(map.view(), g, 3, sel);
    FAIL() << "NaN accepted";
  } catch (const kernels::SelectInputError& e) {
    EXPECT_NE(std::string(e.what()).find("heatmap: NaN at step 1, row 1, col 1"), std::string::npos) << e.what();
  }
  EXPECT_THROW(kernels::select_top_cpu(map.view(), g, 1000, sel), kernels::SelectInputError);
  const std::vector<kernels::Vec2> nan_anchor{{NAN, 0.0}, {0.0, 0.0}};
  map.at(0, 1, 1, 1) = 0.0f;
  EXPECT_THROW(kernels::select_nearest_cpu(map.view(), g, nan_anchor, 0.5f, 1, sel), kernels::SelectInputError);
}

}  // namespace
}  // namespace hoplan

namespace hoplan {
namespace {

TEST(SelectPoints, RingSearchEqualsFullScan) {
  // select_nearest_cpu searches rings around the anchor; the definition is "the count
  // smallest (distance, index) keys over the whole map": compare with that, directly.
  kernels::SelectScratch scratch;  // shared by the sweep's shapes: reuse must not change a selection
  testing::sweep(21, 60, [&scratch](testing::Random& r, int) {
    const kernels::GridSpec g{r.integer(1, 60), r.integer(1, 60), 0.5, 0.0, 0.0};
    const Tensor map = testing::random_occupancy(r, 2, g.rows, g.cols, true);
    const float threshold = static_cast<float>(r.uniform(0, 1));
    const int count = r.integer(0, 50);
    std::vector<kernels::Vec2> anchors;
    for (int t = 0; t < 2; ++t) {
      const double far = r.chance(0.2) ? 3000.0 : 20.0;
      anchors.push_back({r.uniform(-far, far), r.uniform(-far, far)});
    }
    kernels::PointSelection sel;
    kernels::select_nearest_cpu(map.view(), g, anchors, threshold, count, sel, 1);
    kernels::PointSelection reused, top, top_reused;
    kernels::select_nearest_cpu(map.view(), g, anchors, threshold, count, reused, 2, &scratch);
    ASSERT_EQ(sel.counts, reused.counts);
    for (int t = 0; t < 2; ++t)
      for (std::size_t i = 0; i < sel.step(t).size(); ++i) ASSERT_EQ(sel.step(t)[i].pixel, reused.step(t)[i].pixel);
    kernels::select_top_cpu(map.view(), g, count, top, 1);
    kernels::select_top_cpu(map.view(), g, count, top_reused, 2, &scratch);
    ASSERT_EQ(top.counts, top_reused.counts);
    for (int t = 0; t < 2; ++t)
      for (std::size_t i = 0; i < top.step(t).size(); ++i) ASSERT_EQ(top.step(t)[i].pixel, top_reused.step(t)[i].pixel);
    for (int t = 0; t < 2; ++t) {
      const auto anchor = kernels::quantize_anchor(g, anchors[static_cast<std::size_t>(t)]);
      std::vector<std::uint64_t> keys;
      for (int row = 0; row < g.rows; ++row)
        for (int col = 0; col < g.cols; ++col)
          if (map.at(0, t, row, col) >= threshold) keys.push_back(kernels::nearest_key(anchor, row, col, g.cols));
      std::sort(keys.begin(), keys.end());
      keys.resize(std::min(keys.size(), static_cast<std::size_t>(count)));
      ASSERT_EQ(sel.counts[static_cast<std::size_t>(t)], static_cast<int>(keys.size()));
      for (std::size_t i = 0; i < keys.size(); ++i) {
        ASSERT_EQ(sel.step(t)[i].pixel, static_cast<int>(keys[i] & 0xffffffffu)) << "t " << t << " i " << i;
      }
    }
  });
}


TEST(SelectPoints, TopByRowFloorEqualsFullScan) {
  // select_top_cpu scans only the rows that reach the count-th largest row maximum; the
  // definition is "the count smallest top keys over the whole map": compare with that on
  // maps with ties (values on a coarse ladder), negative values and signed zeros, and with
  // count below, at and above the row count.
  kernels::SelectScratch scratch;
  testing::sweep(22, 80, [&scratch](testing::Random& r, int) {
    const kernels::GridSpec g{r.integer(1, 50), r.integer(1, 70), 0.5, 0.0, 0.0};
    const int steps = 3;
    Tensor map({1, steps, g.rows, g.cols}, 0.0f);
    const int ladder = r.integer(1, 6);  // 1: every pixel the same value
    for (float& v : map.storage()) {
      const int rung = r.integer(0, ladder - 1);
      v = r.chance(0.1) ? -0.0f : static_cast<float>(rung) / static_cast<float>(ladder) - (r.chance(0.2) ? 0.5f : 0.0f);
    }
    const int count = r.chance(0.2) ? g.rows : r.integer(0, std::min(kernels::kSelectMaxCount, 2 * g.rows + 3));
    kernels::PointSelection top;
    kernels::select_top_cpu(map.view(), g, count, top, 2, &scratch);
    for (int t = 0; t < steps; ++t) {
      std::vector<std::uint64_t> keys;
      for (int row = 0; row < g.rows; ++row)
        for (int col = 0; col < g.cols; ++col)
          keys.push_back(kernels::top_key(map.at(0, t, row, col), static_cast<std::uint32_t>(row * g.cols + col)));
      std::sort(keys.begin(), keys.end());
      keys.resize(std::min(keys.size(), static_cast<std::size_t>(count)));
      ASSERT_EQ(top.counts[static_cast<std::size_t>(t)], static_cast<int>(keys.size()));
      for (std::size_t i = 0; i < keys.size(); ++i) ASSERT_EQ(top.step(t)[i].pixel, static_cast<int>(keys[i] & 0xffffffffu)) << "t " << t << " i " << i;
    }
    // A NaN anywhere is named where it is, also past the first vector's lanes.
    const int t = r.integer(0, steps - 1), row = r.integer(0, g.rows - 1), col = r.integer(0, g.cols - 1);
    map.at(0, t, row, col) = NAN;
    try {
      kernels::select_top_cpu(map.view(), g, count, top, 2, &scratch);
      FAIL() << "NaN accepted";
    } catch (const kernels::SelectInputError& e) {
      const std::string where = "NaN at step " + std::to_string(t) + ", row " + std::to_string(row) + ", col " + std::to_string(col);
      ASSERT_NE(std::string(e.what()).find(where), std::string::npos) << e.what();
    }
  });
}

}  // namespace
}  // namespace hoplan
