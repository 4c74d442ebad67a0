// CPU raster kernel: closed-form coverage, the top-left rule, hard cases, bad input,
// and the scanline kernel against the per-sample predicate it implements.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "host/tensor/tensor.h"
#include "kernels/raster.h"
#include "tests/support/raster_random.h"

namespace hoplan {
namespace {

using kernels::Coverage;
using kernels::GridSpec;
using kernels::RasterBox;
using kernels::RasterPolygon;
using kernels::RasterPolyline;
using kernels::RasterScene;
using kernels::Vec2;

Tensor rasterize(const RasterScene& s, const GridSpec& g, int channels = 1, Coverage cov = Coverage::Hard) {
  Tensor t({1, channels, g.rows, g.cols});
  kernels::rasterize_cpu(kernels::prepare_raster(s, g, channels, cov), t.view());
  return t;
}

double channel_sum(const Tensor& t, int c) {
  double s = 0;
  for (int y = 0; y < t.shape()[2]; ++y)
    for (int x = 0; x < t.shape()[3]; ++x) s += t.at(0, c, y, x);
  return s;
}

int channel_count(const Tensor& t, int c) {
  int n = 0;
  for (int y = 0; y < t.shape()[2]; ++y)
    for (int x = 0; x < t.shape()[3]; ++x) n += t.at(0, c, y, x) != 0.0f;
  return n;
}

RasterPolygon metre_rect(double x0, double y0, double x1, double y1, int ch = 0, float v = 1.0f) {
  return {{{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}, ch, v};
}

TEST(GridSpec, DesignTransform) {
  const GridSpec g = kernels::kRasterGrid;
  // docs/conventions.md: pixel (r, c) centre at x = 56 - (r + 0.5) res, y = 56 - (c + 0.5) res.
  const Vec2 c = g.pixel_center(0, 0);
  EXPECT_DOUBLE_EQ(c.x, 55.75);
  EXPECT_DOUBLE_EQ(c.y, 55.75);
  const Vec2 e = g.pixel_center(112, 112);  // just behind and right of the ego
  EXPECT_DOUBLE_EQ(e.x, -0.25);
  EXPECT_DOUBLE_EQ(e.y, -0.25);
  int row = -1, col = -1;
  ASSERT_TRUE(g.pixel_of({10.1, -3.3}, row, col));
  EXPECT_EQ(row, 91);   // (56 - 10.1) / 0.5 = 91.8
  EXPECT_EQ(col, 118);  // (56 + 3.3) / 0.5 = 118.6
  // Pixels are half-open in pixel space (v in [r, r + 1)), so in metres the grid is
  // x in (-56, 56]: the top edge belongs to row 0, the bottom edge to no row.
  ASSERT_TRUE(g.pixel_of({56.0, 0.0}, row, col));
  EXPECT_EQ(row, 0);
  EXPECT_FALSE(g.pixel_of({-56.0, 0.0}, row, col));
  const Vec2 uv = g.to_pixel(g.pixel_center(7, 9));
  EXPECT_DOUBLE_EQ(uv.x, 9.5);
  EXPECT_DOUBLE_EQ(uv.y, 7.5);
}

TEST(Raster, AxisAlignedRectangleCoversKnownPixelCount) {
  // 10 m (x) by 6 m (y) at 0.5 m/px, corners on pixel edges: exactly 20 x 12 pixels.
  const GridSpec g = kernels::kRasterGrid;
  RasterScene s;
  s.polygons.push_back(metre_rect(0.0, -3.0, 10.0, 3.0));
  const Tensor t = rasterize(s, g);
  EXPECT_EQ(channel_count(t, 0), 20 * 12);
  // Rows 92..111 (x from 10 down to 0), cols 106..117 (y from 3 down to -3).
  EXPECT_EQ(t.at(0, 0, 92, 106), 1.0f);
  EXPECT_EQ(t.at(0, 0, 111, 117), 1.0f);
  EXPECT_EQ(t.at(0, 0, 91, 106), 0.0f);
  EXPECT_EQ(t.at(0, 0, 112, 117), 0.0f);
  EXPECT_EQ(t.at(0, 0, 92, 118), 0.0f);
  // Anti-aliased: a pixel-aligned rectangle is covered fully, so the sum is its area.
  EXPECT_DOUBLE_EQ(channel_sum(rasterize(s, g, 1, Coverage::AntiAlias4), 0), 240.0);
}

TEST(Raster, EdgesThroughPixelCentresFollowTopLeftRule) {
  // A rectangle whose edges pass exactly through pixel centres: u in [2.5, 6.5),
  // v in [1.5, 4.5) covers centres u = 2.5..5.5 (4) and v = 1.5..3.5 (3).
  const GridSpec g{10, 10, 1.0, 0.0, 0.0};  // top_x = 5, left_y = 5: u = 5 - y, v = 5 - x
  RasterScene s;
  s.polygons.push_back(metre_rect(5 - 4.5, 5 - 6.5, 5 - 1.5, 5 - 2.5));
  const Tensor t = rasterize(s, g);
  EXPECT_EQ(channel_count(t, 0), 12);
  EXPECT_EQ(t.at(0, 0, 1, 2), 1.0f);  // on the top and left edges: inside
  EXPECT_EQ(t.at(0, 0, 4, 2), 0.0f);  // on the bottom edge: outside
  EXPECT_EQ(t.at(0, 0, 1, 6), 0.0f);  // on the right edge: outside
}

TEST(Raster, SharedEdgesCoverEachSampleOnce) {
  // A fan of triangles around a pixel centre, with vertices on pixel centres, in
  // channels 0 and 1 alternately: their union is the square and no pixel is in both.
  const GridSpec g{32, 32, 1.0, 0.0, 0.0};
  const Vec2 c = g.pixel_center(16, 16);
  const Vec2 ring[] = {g.pixel_center(4, 4), g.pixel_center(4, 16), g.pixel_center(4, 28), g.pixel_center(16, 28),
                       g.pixel_center(28, 28), g.pixel_center(28, 16), g.pixel_center(28, 4), g.pixel_center(16, 4)};
  RasterScene s;
  for (int i = 0; i < 8; ++i) s.polygons.push_back({{c, ring[i], ring[(i + 1) % 8]}, i % 2, 1.0f});
  RasterScene whole;
  whole.polygons.push_back({{ring[0], ring[2], ring[4], ring[6]}, 0, 1.0f});
  const Tensor t = rasterize(s, g, 2);
  const Tensor w = rasterize(whole, g, 1);
  int both = 0, either = 0;
  for (int y = 0; y < 32; ++y) {
    for (int x = 0; x < 32; ++x) {
      const bool a = t.at(0, 0, y, x) != 0, b = t.at(0, 1, y, x) != 0;
      both += a && b;
      either += a || b;
      EXPECT_EQ(a || b, w.at(0, 0, y, x) != 0) << "pixel " << y << "," << x;
    }
  }
  EXPECT_EQ(both, 0);
  EXPECT_EQ(either, 24 * 24);  // centres 4.5 .. 27.5 in both axes, half-open
}

TEST(Raster, RotatedSquareAntiAliasedCoverageSumsToItsArea) {
  // A 20 m square rotated by 30 degrees at 0.5 m/px has an area of 1600 px. Each
  // boundary pixel's coverage is quantised to 1/s^2; errors along a boundary of
  // length P pixels average out, and the bound below (|err| <= P / s^2 / 4) holds
  // with a wide margin. The exact figures are checked to stay below it.
  const GridSpec g = kernels::kRasterGrid;
  for (double angle : {0.1, std::numbers::pi / 6, 0.9}) {
    RasterScene s;
    s.boxes.push_back({{3.3, -2.1}, angle, 20.0, 20.0, 0, 1.0f});
    const double area_px = 1600.0, perimeter_px = 160.0;
    for (Coverage cov : {Coverage::AntiAlias2, Coverage::AntiAlias4}) {
      const int spa = static_cast<int>(cov);
      const double sum = channel_sum(rasterize(s, g, 1, cov), 0);
      EXPECT_NEAR(sum, area_px, perimeter_px / (spa * spa) / 4) << "angle " << angle << " samples " << spa;
    }
    const double hard = channel_sum(rasterize(s, g, 1, Coverage::Hard), 0);
    EXPECT_NEAR(hard, area_px, perimeter_px / 4) << "angle " << angle;
  }
}

TEST(Raster, ConcavePolygon) {
  // An L-shape: a 10 x 10 square minus its 5 x 5 top-right quadrant = 75 pixels at 1 m/px.
  const GridSpec g{20, 20, 1.0, 0.0, 0.0};
  RasterScene s;
  s.polygons.push_back({{{0, 0}, {10, 0}, {10, 5}, {5, 5}, {5, 10}, {0, 10}}, 0, 1.0f});
  EXPECT_EQ(channel_count(rasterize(s, g), 0), 75);
  std::reverse(s.polygons[0].points.begin(), s.polygons[0].points.end());  // either winding
  EXPECT_EQ(channel_count(rasterize(s, g), 0), 75);
}

TEST(Raster, DegenerateAndZeroAreaPolygonsCoverNothing) {
  const GridSpec g{16, 16, 1.0, 0.0, 0.0};
  RasterScene s;
  s.polygons.push_back({{}, 0, 1.0f});
  s.polygons.push_back({{{1, 1}}, 0, 1.0f});
  s.polygons.push_back({{{1, 1}, {3, 3}}, 0, 1.0f});
  s.polygons.push_back({{{-5, -5}, {0, 0}, {5, 5}}, 0, 1.0f});          // collinear
  s.polygons.push_back({{{-5, -5}, {5, 5}, {-5, -5}, {5, 5}}, 0, 1.0f});  // there and back
  s.polygons.push_back({{{2, 2}, {2, 2}, {2, 2}}, 0, 1.0f});
  s.polylines.push_back({{{0, 0}, {5, 5}}, 0.0, 0, 1.0f});  // zero width
  s.polylines.push_back({{{0, 0}}, 1.0, 0, 1.0f});          // one point
  s.boxes.push_back({{0, 0}, 0.3, 0.0, 5.0, 0, 1.0f});      // zero length
  const kernels::PreparedRaster p = kernels::prepare_raster(s, g, 1, Coverage::AntiAlias4);
  Tensor t({1, 1, 16, 16});
  kernels::rasterize_cpu(p, t.view());
  EXPECT_EQ(channel_count(t, 0), 0);
}

TEST(Raster, PrimitivesOutsideOrPartlyOutsideTheGrid) {
  const GridSpec g{20, 20, 1.0, 0.0, 0.0};  // x, y in [-10, 10)
  RasterScene s;
  s.polygons.push_back(metre_rect(20, 20, 30, 30));    // wholly outside
  s.polygons.push_back(metre_rect(-30, -30, -11, 40));  // outside, spanning
  s.polygons.push_back(metre_rect(5, 5, 50, 50));      // partly: x in [5, 10), y in [5, 10) -> 25 px
  const kernels::PreparedRaster p = kernels::prepare_raster(s, g, 1, Coverage::Hard);
  EXPECT_EQ(p.primitives.size(), 1u);  // the outside ones are dropped in setup
  EXPECT_EQ(channel_count(rasterize(s, g), 0), 25);
}

TEST(Raster, VeryLargeCoordinates) {
  // UTM-scale grid origin, and a polygon spanning a continent around it.
  const GridSpec g{64, 64, 0.5, 664123.25, 3997456.75};
  RasterScene s;
  s.polygons.push_back(metre_rect(g.center_x - 4e6, g.center_y - 4e6, g.center_x + 4e6, g.center_y + 4e6));
  EXPECT_EQ(channel_count(rasterize(s, g), 0), 64 * 64);
  // A 4 x 4 m square at the same origin lands exactly as it would at (0, 0).
  RasterScene small;
  small.polygons.push_back(metre_rect(g.center_x, g.center_y, g.center_x + 4, g.center_y + 4));
  EXPECT_EQ(channel_count(rasterize(small, g), 0), 64);
  // Coordinates at 1e11 m from the grid still clip correctly (1e12 pixels is the limit).
  RasterScene far;
  far.polygons.push_back({{{-1e11, -1.0}, {1e11, -1.0}, {1e11, 1.0}, {-1e11, 1.0}}, 0, 1.0f});
  const GridSpec g0{64, 64, 0.5, 0.0, 0.0};
  EXPECT_EQ(channel_count(rasterize(far, g0), 0), 64 * 4);
}

TEST(Raster, NanInfAndBadFieldsAreClearErrors) {
  const GridSpec g{8, 8, 1.0, 0.0, 0.0};
  auto message = [&](const RasterScene& s, int channels = 1) -> std::string {
    try {
      kernels::prepare_raster(s, g, channels, Coverage::Hard);
    } catch (const kernels::RasterInputError& e) {
      return e.what();
    }
    return "no error";
  };
  RasterScene s;
  s.polygons.push_back(metre_rect(0, 0, 1, 1));
  s.polygons.push_back({{{0, 0}, {NAN, 1}, {1, 1}}, 0, 1.0f});
  EXPECT_NE(message(s).find("polygon 1, point 1: coordinate is NaN or infinite"), std::string::npos) << message(s);
  s.polygons.pop_back();
  s.polylines.push_back({{{0, 0}, {INFINITY, 1}}, 0.5, 0, 1.0f});
  EXPECT_NE(message(s).find("polyline 0, point 1"), std::string::npos) << message(s);
  s.polylines.clear();
  s.boxes.push_back({{0, 0}, 0.0, -1.0, 1.0, 0, 1.0f});
  EXPECT_NE(message(s).find("box 0: length must be finite and >= 0"), std::string::npos) << message(s);
  s.boxes = {{{0, 0}, NAN, 1.0, 1.0, 0, 1.0f}};
  EXPECT_NE(message(s).find("box 0: heading"), std::string::npos) << message(s);
  s.boxes = {{{0, 0}, 0.0, 1.0, 1.0, 3, 1.0f}};
  EXPECT_NE(message(s).find("box 0: channel 3 is outside [0, 1)"), std::string::npos) << message(s);
  s.boxes = {{{0, 0}, 0.0, 1.0, 1.0, 0, NAN}};
  EXPECT_NE(message(s).find("box 0: value is NaN"), std::string::npos) << message(s);
  s.boxes = {{{1e13, 0}, 0.0, 1.0, 1.0, 0, 1.0f}};
  EXPECT_NE(message(s).find("more than 1e12 pixels"), std::string::npos) << message(s);
  EXPECT_THROW(kernels::prepare_raster({}, GridSpec{0, 8, 1.0, 0, 0}, 1, Coverage::Hard), kernels::RasterInputError);
  EXPECT_THROW(kernels::prepare_raster({}, GridSpec{8, 8, 0.0, 0, 0}, 1, Coverage::Hard), kernels::RasterInputError);
  Tensor wrong({1, 2, 8, 8});
  EXPECT_THROW(kernels::rasterize_cpu(kernels::prepare_raster({}, g, 1, Coverage::Hard), wrong.view()),
               kernels::RasterInputError);
}

TEST(Raster, ValuesCombineByMaxPerChannel) {
  const GridSpec g{8, 8, 1.0, 0.0, 0.0};
  RasterScene s;
  s.polygons.push_back(metre_rect(-4, -4, 4, 4, 0, 0.25f));
  s.polygons.push_back(metre_rect(-2, -2, 2, 2, 0, 0.75f));
  s.polygons.push_back(metre_rect(-1, -1, 1, 1, 0, 0.5f));  // lower than 0.75: no effect
  s.boxes.push_back({{0, 0}, 0.0, 8.0, 8.0, 1, 0.1f});
  const Tensor t = rasterize(s, g, 2);
  EXPECT_EQ(t.at(0, 0, 0, 0), 0.25f);
  EXPECT_EQ(t.at(0, 0, 4, 4), 0.75f);
  EXPECT_EQ(t.at(0, 0, 2, 2), 0.75f);
  EXPECT_EQ(channel_count(t, 1), 64);
  EXPECT_EQ(t.at(0, 1, 3, 3), 0.1f);
  // Max-combined with what the output already holds.
  Tensor pre({1, 2, 8, 8}, 0.5f);
  kernels::rasterize_cpu(kernels::prepare_raster(s, g, 2, Coverage::Hard), pre.view());
  EXPECT_EQ(pre.at(0, 0, 0, 0), 0.5f);
  EXPECT_EQ(pre.at(0, 0, 4, 4), 0.75f);
}

TEST(Raster, PolylineWithWidthCoversItsRectangle) {
  // A 20 m polyline along y at 0.5 m/px, 2 m wide, sample points off edges:
  // 40 px long, 4 px wide; joins between collinear segments add nothing.
  const GridSpec g = kernels::kRasterGrid;
  RasterScene s;
  s.polylines.push_back({{{10.0, -10.0}, {10.0, -3.0}, {10.0, 4.0}, {10.0, 10.0}}, 2.0, 0, 1.0f});
  EXPECT_EQ(channel_count(rasterize(s, g), 0), 40 * 4);
  // A right-angle bend: the outer bevel fills the corner's triangle, the union is
  // counted once (anti-aliased sum = area: two 10 x 1 m arms + 1 m^2 corner square
  // half filled by the bevel, at 4 px per m^2).
  RasterScene bend;
  bend.polylines.push_back({{{0.0, 0.0}, {10.0, 0.0}, {10.0, 10.0}}, 1.0, 0, 1.0f});
  const double expected = (10.0 * 1.0 + 10.0 * 1.0 - 0.25 + 0.125) * 4;  // arms overlap 0.5x0.5, bevel adds 0.125
  EXPECT_NEAR(channel_sum(rasterize(bend, g, 1, Coverage::AntiAlias4), 0), expected, 2.0);
}

TEST(Raster, OrientedBoxCoversKnownPixelCount) {
  const GridSpec g = kernels::kRasterGrid;
  RasterScene s;
  // 90-degree box: 4 m along y, 2 m along x, on pixel edges: 8 x 4 pixels.
  s.boxes.push_back({{5.0, 5.0}, std::numbers::pi / 2, 4.0, 2.0, 0, 1.0f});
  EXPECT_EQ(channel_count(rasterize(s, g), 0), 32);
}

TEST(Raster, ThousandsOfPrimitives) {
  const GridSpec g = kernels::kRasterGrid;
  RasterScene s;
  testing::Random r(7);
  for (int i = 0; i < 5000; ++i) {
    s.boxes.push_back({{r.uniform(-60, 60), r.uniform(-60, 60)}, r.uniform(-3, 3), 4.5, 2.0, i % 4, 1.0f});
  }
  const kernels::PreparedRaster p = kernels::prepare_raster(s, g, 4, Coverage::AntiAlias2);
  EXPECT_GT(p.primitives.size(), 4000u);
  Tensor fast({1, 4, 224, 224}), slow({1, 4, 224, 224});
  kernels::rasterize_cpu(p, fast.view());
  kernels::rasterize_cpu_bruteforce(p, slow.view());
  EXPECT_TRUE(testing::equivalent(slow, fast, testing::Tolerance::exact()));
}

TEST(Raster, ConvexRowsAndGeneralRowsBothEqualThePerSamplePredicate) {
  // The scan takes one of two paths per primitive: convex ones (one down and one up
  // crossing a sample row) write each anti-aliased pixel row whole, full pixels at once and
  // only the end pixels counted; the rest sort crossings per row. Slivers thinner than a
  // sample row (some sample rows of a pixel row have no span), long thin boxes at shallow
  // angles (end zones as wide as the span), shapes with holes and overlapping polylines
  // (the general path) must all give the brute force's bits, over a pre-filled output.
  const GridSpec g{40, 56, 0.5, 0.3, -0.2};
  RasterScene s;
  s.boxes.push_back({{1.0, 2.0}, 0.02, 18.0, 0.07, 0, 0.7f});    // a sliver, nearly along the rows
  s.boxes.push_back({{-3.0, -4.0}, 1.55, 16.0, 0.2, 0, 0.9f});   // nearly along the columns
  s.boxes.push_back({{4.0, -6.0}, 0.3, 12.0, 5.0, 1, 1.3f});     // wide, full pixels in every row
  s.polygons.push_back({{{-8, -8}, {8, -8}, {8, 8}, {-8, 8}, {-8, -8}, {-4, -4}, {-4, 4}, {4, 4}, {4, -4}, {-4, -4}}, 1, 0.6f});
  s.polylines.push_back({{{-9, 9}, {9, -9}, {-9, -9}, {9, 9}}, 0.6, 0, 1.0f});  // crosses itself
  for (Coverage cov : {Coverage::Hard, Coverage::AntiAlias2, Coverage::AntiAlias4}) {
    const kernels::PreparedRaster p = kernels::prepare_raster(s, g, 2, cov);
    Tensor fast({1, 2, g.rows, g.cols}), slow({1, 2, g.rows, g.cols});
    for (std::size_t i = 0; i < fast.size(); ++i) fast.data()[i] = slow.data()[i] = 0.05f * static_cast<float>(i % 7);
    kernels::rasterize_cpu(p, fast.view());
    kernels::rasterize_cpu_bruteforce(p, slow.view());
    ASSERT_TRUE(testing::equivalent(slow, fast, testing::Tolerance::exact())) << "samples " << static_cast<int>(cov);
    EXPECT_GT(channel_count(fast, 1), 0);
  }
}

TEST(Raster, ScanlineMatchesPerSamplePredicateExactly) {
  // rasterize_cpu (scanline, exact integer stepping) against rasterize_cpu_bruteforce
  // (sample_winding at every sample): identical floats, every mode, random scenes.
  // The setup and scan scratch are shared by the whole sweep, as a planner keeps them:
  // reused buffers must give the bits fresh ones give.
  kernels::RasterPrepareScratch prepare_scratch;
  kernels::RasterScratch scan_scratch;
  kernels::PreparedRaster reused;
  testing::sweep(1234, 150, [&](testing::Random& r, int) {
    const GridSpec g = testing::random_grid(r, 48);
    const int channels = r.integer(1, 3);
    const RasterScene s = testing::random_scene(r, g, channels, 12);
    for (Coverage cov : {Coverage::Hard, Coverage::AntiAlias2, Coverage::AntiAlias4}) {
      const kernels::PreparedRaster p = kernels::prepare_raster(s, g, channels, cov);
      Tensor fast({1, channels, g.rows, g.cols}), slow({1, channels, g.rows, g.cols});
      kernels::rasterize_cpu(p, fast.view());
      kernels::rasterize_cpu_bruteforce(p, slow.view());
      ASSERT_TRUE(testing::equivalent(slow, fast, testing::Tolerance::exact())) << "samples " << static_cast<int>(cov);
      kernels::prepare_raster(s, g, channels, cov, reused, &prepare_scratch);
      Tensor again({1, channels, g.rows, g.cols});
      kernels::rasterize_cpu(reused, again.view(), &scan_scratch);
      ASSERT_TRUE(testing::equivalent(fast, again, testing::Tolerance::exact())) << "reused scratch";
    }
  });
}

bool flagged_as_pieces(const kernels::PreparedRaster& p, std::size_t primitive) {
  const auto& prim = p.primitives.at(primitive);
  return p.edge_flags.size() == p.edges.size() &&
         (p.edge_flags[static_cast<std::size_t>(prim.first_edge)] & kernels::PreparedRaster::kPieces);
}

TEST(Raster, PolylinesScannedAsPiecesMatchThePredicateExactly) {
  // Hard mode scans a polyline's quads one by one (PreparedRaster::edge_flags) when none
  // is clipped and snapping cannot flip one: sharp zigzags, self-crossings, short
  // segments and widths down to the threshold must still give the brute force's bits.
  testing::sweep(4321, 200, [](testing::Random& r, int) {
    const GridSpec g{r.integer(8, 64), r.integer(8, 64), r.chance(0.5) ? 0.5 : r.uniform(0.1, 1.0), 0.0, 0.0};
    RasterScene s;
    const int lines = r.integer(1, 4);
    for (int i = 0; i < lines; ++i) {
      // Inside the grid, away from the guard band; widths from 6/256 px to 4 px.
      const double width_px = r.chance(0.3) ? r.uniform(6.0 / 256, 0.2) : r.uniform(0.2, 4.0);
      RasterPolyline l{{}, width_px * g.resolution, 0, r.chance(0.5) ? 1.0f : 0.5f};
      const double hx = 0.5 * g.rows * g.resolution - 2.5 * width_px * g.resolution - 0.5;
      const double hy = 0.5 * g.cols * g.resolution - 2.5 * width_px * g.resolution - 0.5;
      if (hx <= 0 || hy <= 0) continue;
      Vec2 at{r.uniform(-hx, hx), r.uniform(-hy, hy)};
      const int k = r.integer(2, 14);
      for (int j = 0; j < k; ++j) {
        l.points.push_back(at);
        const double step = (r.chance(0.3) ? r.uniform(0.05, 0.5) : r.uniform(0.5, 6.0)) * g.resolution;
        const double a = r.uniform(-std::numbers::pi, std::numbers::pi);
        at = {std::clamp(at.x + step * std::cos(a), -hx, hx), std::clamp(at.y + step * std::sin(a), -hy, hy)};
      }
      s.polylines.push_back(l);
    }
    const kernels::PreparedRaster p = kernels::prepare_raster(s, g, 1, Coverage::Hard);
    Tensor fast({1, 1, g.rows, g.cols}), slow({1, 1, g.rows, g.cols});
    for (std::size_t i = 0; i < fast.size(); ++i) fast.data()[i] = slow.data()[i] = 0.25f * static_cast<float>(i % 3);
    kernels::rasterize_cpu(p, fast.view());
    kernels::rasterize_cpu_bruteforce(p, slow.view());
    ASSERT_TRUE(testing::equivalent(slow, fast, testing::Tolerance::exact()));
  });
}

TEST(Raster, OnlyUnclippedPolylinesInHardModeAreFlaggedAsPieces) {
  const GridSpec g{40, 40, 0.5, 0.0, 0.0};
  RasterScene s;
  s.polylines.push_back({{{-5, -5}, {0, 3}, {4, -2}}, 0.5, 0, 1.0f});                // inside: pieces
  s.polylines.push_back({{{-5, 5}, {0, -3}, {4, 2}}, 0.001, 0, 1.0f});               // 1/500 px wide: snapping could flip a quad
  s.polylines.push_back({{{-5, 8}, {-4.9999, 8.0001}, {4, 8}}, 0.5, 0, 1.0f});       // a segment of 1/3500 px
  s.polylines.push_back({{{0, 0}, {9.9, 0}, {30, 0}}, 0.5, 0, 1.0f});                // its second quad is clipped
  const kernels::PreparedRaster hard = kernels::prepare_raster(s, g, 1, Coverage::Hard);
  ASSERT_EQ(hard.primitives.size(), 4u);
  EXPECT_TRUE(flagged_as_pieces(hard, 0));
  EXPECT_FALSE(flagged_as_pieces(hard, 1));
  EXPECT_FALSE(flagged_as_pieces(hard, 2));
  EXPECT_FALSE(flagged_as_pieces(hard, 3));
  const kernels::PreparedRaster aa = kernels::prepare_raster(s, g, 1, Coverage::AntiAlias2);
  for (std::size_t i = 0; i < aa.primitives.size(); ++i) EXPECT_FALSE(flagged_as_pieces(aa, i)) << i;
  for (const auto* p : {&hard, &aa}) {
    Tensor fast({1, 1, g.rows, g.cols}), slow({1, 1, g.rows, g.cols});
    kernels::rasterize_cpu(*p, fast.view());
    kernels::rasterize_cpu_bruteforce(*p, slow.view());
    EXPECT_TRUE(testing::equivalent(slow, fast, testing::Tolerance::exact()));
  }
}

}  // namespace
}  // namespace hoplan
