// Clipping to a box, in closed form: the polygon clip (and its allocation-free form with
// reused buffers) and the polyline runs (as vectors and as spans of the line).
#include <gtest/gtest.h>

#include <vector>

#include "host/scene/geometry.h"

namespace hoplan::scene {
namespace {

const Aabb kBox{0.0, 0.0, 10.0, 10.0};

// A square from (-5, -5) to (5, 5) clipped to [0, 10]^2 is the square (0, 0)-(5, 5): its
// area 25, every vertex inside the box.
TEST(Geometry, ClipPolygonCutsToTheBox) {
  const Polygon square{{-5, -5}, {5, -5}, {5, 5}, {-5, 5}};
  const Polygon out = clip_polygon(square, kBox);
  ASSERT_GE(out.size(), 4u);
  double area = 0.0;
  for (std::size_t i = 0; i < out.size(); ++i) {
    const Point a = out[i], b = out[(i + 1) % out.size()];
    area += a.x * b.y - b.x * a.y;
    EXPECT_GE(a.x, 0.0);
    EXPECT_GE(a.y, 0.0);
    EXPECT_LE(a.x, 5.0);
    EXPECT_LE(a.y, 5.0);
  }
  EXPECT_NEAR(0.5 * std::abs(area), 25.0, 1e-12);
  // Wholly outside: empty.
  EXPECT_TRUE(clip_polygon(Polygon{{20, 20}, {30, 20}, {30, 30}}, kBox).empty());
}

// The buffer form gives the same points, whatever the buffers held, and reuses them: the
// second clip into the same buffers allocates nothing (their capacity is kept).
TEST(Geometry, ClipPolygonIntoReusesItsBuffers) {
  const Polygon square{{-5, -5}, {5, -5}, {5, 5}, {-5, 5}};
  Polygon out{{99, 99}}, scratch{{1, 2}, {3, 4}};
  clip_polygon_into(square, kBox, out, scratch);
  const Polygon expected = clip_polygon(square, kBox);
  ASSERT_EQ(out.size(), expected.size());
  for (std::size_t i = 0; i < out.size(); ++i) {
    EXPECT_EQ(out[i].x, expected[i].x);
    EXPECT_EQ(out[i].y, expected[i].y);
  }
  const Point* out_data = out.data();
  const Point* scratch_data = scratch.data();
  clip_polygon_into(square, kBox, out, scratch);
  // Four passes swap the two buffers an even number of times: each is where it was.
  EXPECT_EQ(out.data(), out_data);
  EXPECT_EQ(scratch.data(), scratch_data);
}

// A line in and out of the box: x from -10 to 30 along y = 5 with points every 10 m, then
// off to y = 50 and back in. Runs are the stretches whose segments meet the box, each whole.
TEST(Geometry, ClippedRunsAreTheStretchesThatMeetTheBox) {
  const Polyline line{{-20, 5}, {-10, 5}, {0, 5}, {10, 5}, {20, 5}, {30, 5}, {30, 50}, {5, 50}, {5, 8}};
  const std::vector<Polyline> runs = clip_polyline(line, kBox);
  ASSERT_EQ(runs.size(), 2u);
  ASSERT_EQ(runs[0].size(), 4u);  // (-10, 5) .. (20, 5): segments -10..0, 0..10, 10..20
  EXPECT_EQ(runs[0].front().x, -10.0);
  EXPECT_EQ(runs[0].back().x, 20.0);
  ASSERT_EQ(runs[1].size(), 2u);  // (5, 50) -> (5, 8)
  EXPECT_EQ(runs[1].front().y, 50.0);
  // The span form names the same stretches of the line itself.
  std::vector<std::span<const Point>> spans;
  for_each_clipped_run(line, kBox, [&](std::span<const Point> run) { spans.push_back(run); });
  ASSERT_EQ(spans.size(), 2u);
  EXPECT_EQ(spans[0].data(), line.data() + 1);
  EXPECT_EQ(spans[0].size(), 4u);
  EXPECT_EQ(spans[1].data(), line.data() + 7);
  EXPECT_EQ(spans[1].size(), 2u);
  // A line of one point has no segment.
  EXPECT_TRUE(clip_polyline(Polyline{{5, 5}}, kBox).empty());
}

}  // namespace
}  // namespace hoplan::scene
