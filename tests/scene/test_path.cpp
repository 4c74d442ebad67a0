// Paths and polyline geometry: project_near (which skips blocks of segments that cannot
// hold a nearer point) equals the exhaustive per-segment minimum, and peak curvature has
// its closed forms.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "host/scene/geometry.h"
#include "host/scene/path.h"
#include "host/synth/town.h"

namespace hoplan::scene {
namespace {

// A long route through a few turns: lanes and connectors on from the town's first lane,
// a connector drawn from `rng` at each lane's end.
std::vector<MapId> route_through_turns(const synth::Town& town, const Map& map, std::mt19937_64& rng) {
  std::vector<MapId> route{town.map.lanes.front().id};
  for (int k = 0; k < 6; ++k) {
    const Lane* l = map.lane(route.back());
    if (l->outgoing.empty()) break;
    const MapId c = l->outgoing[rng() % l->outgoing.size()];
    route.push_back(c);
    route.push_back(map.lane_connector(c)->to_lane);
  }
  return route;
}

TEST(Path, ProjectNearEqualsTheExhaustiveMinimumOverItsWindow) {
  const synth::Town town = synth::make_town(5);
  const Map map(town.map);
  std::mt19937_64 rng(3);
  const Path path(map, route_through_turns(town, map, rng));
  ASSERT_GT(path.length(), 300.0);
  std::uniform_real_distribution<double> arc(0.0, path.length()), side(-30.0, 30.0), window(0.0, 120.0);
  for (int i = 0; i < 400; ++i) {
    const double s = arc(rng);
    const Point p = to_global(path.pose(s), {side(rng), side(rng)});
    const double hint = arc(rng), back = window(rng), ahead = window(rng);
    const Projection got = path.project_near(p, hint, back, ahead);
    // Exhaustive: the window in steps of a quarter segment, each a window of its own.
    double best = INFINITY;
    for (double x = hint - back; x < hint + ahead; x += 0.125) best = std::min(best, path.project_near(p, x, 0.0, 0.0).distance);
    best = std::min(best, path.project_near(p, hint + ahead, 0.0, 0.0).distance);
    EXPECT_NEAR(got.distance, best, 1e-12) << "point " << i;
    EXPECT_NEAR(distance(path.pose(got.arc).point(), p), got.distance, 1e-6) << "point " << i;  // the arc names the nearest point
  }
}

TEST(Path, APoseLiesOnTheSegmentItsArcFallsIn) {
  // segment() guesses the knot from the mean spacing and walks to it: wherever the knots
  // are unevenly spaced (joins, connectors), pose(s) must still be s along the path, which
  // a wrong segment (t clamped to one of its ends) would not be.
  const synth::Town town = synth::make_town(7);
  const Map map(town.map);
  std::mt19937_64 rng(11);
  const Path path(map, route_through_turns(town, map, rng));
  ASSERT_GT(path.length(), 100.0);
  std::uniform_real_distribution<double> arc(0.0, path.length());
  for (int i = 0; i < 2000; ++i) {
    const double s = i == 0 ? 0.0 : i == 1 ? path.length() : arc(rng);
    const Pose p = path.pose(s);
    EXPECT_NEAR(path.project_near(p.point(), s, 0.0, 0.0).arc, s, 1e-6) << "s = " << s;
    EXPECT_LE(distance(p.point(), path.pose(s + 1e-3).point()), 1e-3 + 1e-9) << "s = " << s;
  }
  // Beyond either end: the end poses, as clamped.
  EXPECT_EQ(path.pose(-5.0).point().x, path.pose(0.0).point().x);
  EXPECT_EQ(path.pose(path.length() + 5.0).point().y, path.pose(path.length()).point().y);
}

TEST(Geometry, WrapAngleIsRemaindersIntoTheHalfOpenInterval) {
  // The fast path for angles already in (-pi, pi] gives what remainder() gives them.
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> angle(-4.0 * std::numbers::pi, 4.0 * std::numbers::pi);
  const auto slow = [](double a) {
    a = std::remainder(a, 2.0 * std::numbers::pi);
    return a <= -std::numbers::pi ? a + 2.0 * std::numbers::pi : a;
  };
  for (int i = 0; i < 10000; ++i) {
    const double a = angle(rng);
    EXPECT_EQ(wrap_angle(a), slow(a)) << a;
  }
  for (double a : {std::numbers::pi, -std::numbers::pi, 0.0, -0.0, std::nextafter(std::numbers::pi, 0.0), std::nextafter(-std::numbers::pi, 0.0)})
    EXPECT_EQ(wrap_angle(a), slow(a)) << a;
  EXPECT_EQ(wrap_angle(-std::numbers::pi), std::numbers::pi);
}

TEST(Geometry, PeakCurvatureIsTheTurnOverTheMeanSegment) {
  // A kink of 0.3 rad between a 2 m and a 4 m segment: 0.3 / 3.
  const Polyline kink{{0, 0}, {2, 0}, {2 + 4 * std::cos(0.3), 4 * std::sin(0.3)}};
  const CurvaturePeak k = peak_curvature(kink);
  EXPECT_NEAR(k.curvature, 0.1, 1e-12);
  EXPECT_EQ(k.vertex, 1u);
  // Points 2 m apart on a circle of radius 50: every vertex turns by 2 asin(1 / 50) over 2 m.
  Polyline arc{{-10, 0}, {0, 0}};
  const double step = 2.0 * std::asin(1.0 / 50.0);
  for (int i = 1; i <= 20; ++i) arc.push_back({50.0 * std::sin(i * step), 50.0 - 50.0 * std::cos(i * step)});
  const CurvaturePeak c = peak_curvature(arc);
  EXPECT_NEAR(c.curvature, std::asin(1.0 / 50.0), 1e-9);
  EXPECT_GE(c.vertex, 2u);  // the straight-to-arc vertex turns by half as much
  EXPECT_EQ(peak_curvature(Polyline{{0, 0}, {1, 0}, {2, 0}}).curvature, 0.0);
}

}  // namespace
}  // namespace hoplan::scene
