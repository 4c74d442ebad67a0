// Paths and polyline geometry: project_near (which skips blocks of segments that cannot
// hold a nearer point) equals the exhaustive per-segment minimum and, given a bound, the
// same projection or one beyond the bound; resample is pose_at at even steps, to the bit;
// peak curvature has its closed forms.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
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

// That route's path in town `town_seed` (a Path keeps no reference to its map).
Path path_through_turns(std::uint64_t town_seed, std::mt19937_64& rng) {
  const synth::Town town = synth::make_town(town_seed);
  const Map map(town.map);
  return Path(map, route_through_turns(town, map, rng));
}

TEST(Path, ProjectNearEqualsTheExhaustiveMinimumOverItsWindow) {
  std::mt19937_64 rng(3);
  const Path path = path_through_turns(5, rng);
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

TEST(Path, ProjectNearWithinFindsTheSameNearestOrSaysItIsFarther) {
  // The bound only lets the search stop early: within it, the same projection bit for bit;
  // beyond it, an answer the caller rejects (its distance over the bound).
  std::mt19937_64 rng(9);
  const Path path = path_through_turns(6, rng);
  ASSERT_GT(path.length(), 300.0);
  std::uniform_real_distribution<double> arc(0.0, path.length()), side(-15.0, 15.0), off(-40.0, 40.0), window(0.0, 90.0),
      bound(0.2, 12.0);
  int inside = 0, beyond = 0;
  for (int i = 0; i < 2000; ++i) {
    const double s = arc(rng);
    const Point p = to_global(path.pose(s), {side(rng), side(rng)});
    const double hint = s + off(rng), back = window(rng), ahead = window(rng), within = bound(rng);
    const Projection all = path.project_near(p, hint, back, ahead);
    const Projection near = path.project_near(p, hint, back, ahead, within);
    if (all.distance <= within) {
      ++inside;
      EXPECT_EQ(near.arc, all.arc) << "point " << i;
      EXPECT_EQ(near.lateral, all.lateral) << "point " << i;
      EXPECT_EQ(near.distance, all.distance) << "point " << i;
    } else {
      ++beyond;
      EXPECT_GT(near.distance, within) << "point " << i;
    }
  }
  EXPECT_GT(inside, 100);  // both cases were exercised
  EXPECT_GT(beyond, 100);
  // A point exactly on the path at the bound's edge is found: distance 0 <= any bound.
  const Pose on = path.pose(0.5 * path.length());
  EXPECT_NEAR(path.project_near(on.point(), 0.5 * path.length(), 5.0, 5.0, 0.0).distance, 0.0, 1e-9);
}

TEST(Geometry, ResampleIsPoseAtAtEvenArcSteps) {
  // resample walks the segments itself (lengths computed once): it must give pose_at's
  // points to the bit, since the world's paths, and so every log it writes, are built on it.
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> step_len(0.05, 7.0), turn(-0.8, 0.8), spacing(0.2, 3.0);
  for (int trial = 0; trial < 50; ++trial) {
    Polyline line{{100.0 * turn(rng), 100.0 * turn(rng)}};
    double h = 3.0 * turn(rng);
    const int n = 2 + static_cast<int>(rng() % 60);
    for (int k = 0; k < n; ++k) {
      h += turn(rng);
      const double l = trial % 7 == 0 && k == 3 ? 0.0 : step_len(rng);  // a repeated point now and then
      line.push_back(line.back() + Point{l * std::cos(h), l * std::sin(h)});
    }
    const double step = spacing(rng);
    const Polyline got = resample(line, step);
    const double total = polyline_length(line);
    const int m = std::max(1, static_cast<int>(std::ceil(total / step)));
    ASSERT_EQ(got.size(), static_cast<size_t>(m) + 1);
    for (int i = 0; i <= m; ++i) {
      const Point want = pose_at(line, total * i / m).point();
      EXPECT_EQ(got[static_cast<size_t>(i)].x, want.x) << "trial " << trial << " sample " << i;
      EXPECT_EQ(got[static_cast<size_t>(i)].y, want.y) << "trial " << trial << " sample " << i;
    }
  }
  // Degenerate lines: a single point and none.
  EXPECT_EQ(resample(Polyline{{3.0, 4.0}}, 1.0).front().x, 3.0);
  EXPECT_EQ(resample(Polyline{}, 1.0).size(), 2u);
}

TEST(Path, APoseLiesOnTheSegmentItsArcFallsIn) {
  // segment() guesses the knot from the mean spacing and walks to it: wherever the knots
  // are unevenly spaced (joins, connectors), pose(s) must still be s along the path, which
  // a wrong segment (t clamped to one of its ends) would not be.
  std::mt19937_64 rng(11);
  const Path path = path_through_turns(7, rng);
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
