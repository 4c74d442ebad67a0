// The collision-map pipeline (host/collision) end to end on the CPU kernels: empty maps
// give no points; an obstacle gives points on it; the synthetic problems are sane.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "host/collision/collision_map.h"
#include "host/planners/hoplan_planner.h"
#include "host/solver/post_solver.h"
#include "host/eval/synthetic_problems.h"

namespace hoplan {
namespace {

TEST(CollisionMap, AllDrivableAndEmptyGivesNoCollisionPoints) {
  ops::CollisionOps ops{ops::ComputeDevice()};
  collision::CollisionMapConfig c;
  Tensor agent({1, 16, 224, 224}, 0.0f), st({1, 1, 224, 224}, 0.0f), dr({1, 1, 224, 224}, 1.0f);
  Tensor heat({1, 16, 448, 448}, 0.0f);
  std::vector<solver::State> tau;
  for (int t = 0; t < 16; ++t) tau.push_back({2.0 * (t + 1), 0.0, 0.0, 4.0});
  collision::CollisionMap m;
  collision::build_collision_map(ops, c, agent, st, dr, heat, tau, m);
  for (int t = 0; t < 16; ++t) EXPECT_EQ(m.collision.counts[t], 0);
  // The heatmap selection still returns its S_h (all zero-valued, by index).
  EXPECT_EQ(m.heatmap.counts[0], c.heatmap_points);
  EXPECT_EQ(m.footprints.shape(), (Shape{1, 16, 19, 19}));
}

TEST(CollisionMap, ObstacleAheadGivesPointsAroundIt) {
  ops::CollisionOps ops{ops::ComputeDevice()};
  ops::RasterOp raster{ops::ComputeDevice()};
  collision::CollisionMapConfig c;
  kernels::RasterScene road, statics;
  road.boxes.push_back({{0, 0}, 0.0, 200.0, 10.0, 0, 1.0f});      // a straight 10 m wide road
  statics.boxes.push_back({{20.0, 0.0}, 0.0, 4.7, 2.0, 0, 1.0f});  // a parked car on it, 20 m ahead
  Tensor dr, st;
  collision::rasterize_plane(raster, road, c.grid, dr);
  collision::rasterize_plane(raster, statics, c.grid, st);
  Tensor agent({1, 16, 224, 224}, 0.0f), heat({1, 16, 448, 448}, 0.0f);
  std::vector<solver::State> tau;
  for (int t = 0; t < 16; ++t) tau.push_back({2.5 * (t + 1), 0.0, 0.0, 5.0});  // straight through the car
  collision::CollisionMap m;
  collision::build_collision_map(ops, c, agent, st, dr, heat, tau, m);
  // Step 7 (tau at x = 20 m) sits in the car: its nearest colliding rear-axle positions
  // are right there: the nearest 40 lie within the car grown by the footprint (about
  // 5 m); the rest of the S_o reach the road's edges (|y| >= 5 - 1.15 m).
  ASSERT_EQ(m.collision.counts[7], c.collision_points);
  int i = 0;
  for (const auto& p : m.collision.step(7)) {
    EXPECT_NEAR(p.position.x, 20.0, 6.0);
    EXPECT_NEAR(p.position.y, 0.0, i++ < 40 ? 3.5 : 5.0);
    EXPECT_GE(p.weight, c.collision_threshold);
  }
  EXPECT_LT(std::hypot(m.collision.step(7)[0].position.x - 20.0, m.collision.step(7)[0].position.y), 0.5);
  // A rear axle 2.5 m from the car's centre still overlaps it: the overlap is real.
  int row = 0, col = 0;
  ASSERT_TRUE(c.grid.pixel_of({17.5, 0.0}, row, col));
  EXPECT_GT(m.overlap.at(0, 7, row, col), 0.3f);
}

// footprint_overlap, closed form: the half-plane y > 0 is non-drivable; pixel edges lie on
// multiples of 0.5 m, so y = 0 is one. A Pacifica (rear axle -> front 4.049 m, rear 1.127 m,
// width 2.297 m) at y = -0.5 heading east covers y in [-1.65, 0.65]: 0.65 / 2.297 of it is
// over the line. Heading north at y = -3 it covers y in [-4.127, 1.049]: 1.049 / 5.176. The
// lattice holds 19 samples across and 42 along, so half a sample's share is the tolerance.
TEST(CollisionMap, FootprintOverlapIsThePlansOwnPose) {
  collision::CollisionMapConfig c;
  collision::CollisionMap m;
  m.non_drivable = Tensor({1, 16, c.grid.rows, c.grid.cols}, 0.0f);
  m.overlap = Tensor({1, 16, c.grid.rows, c.grid.cols}, 0.0f);  // O^ of a tau^ that saw no collision
  for (int t = 0; t < 16; ++t)
    for (int r = 0; r < c.grid.rows; ++r)
      for (int col = 0; col < c.grid.cols; ++col)
        if (c.grid.pixel_center(r, col).y > 0.0) m.non_drivable.at(0, t, r, col) = 1.0f;
  const std::vector<solver::State> knots{{0, 0, 0, 0}, {10.0, -0.5, 0.0, 5.0}, {10.0, -3.0, M_PI / 2, 5.0}, {10.0, -6.0, 0.0, 5.0},
                                         {500.0, 0.0, 0.0, 5.0}};
  const auto own = collision::footprint_overlap(m, c.grid, knots);
  ASSERT_EQ(own.size(), 4u);
  EXPECT_NEAR(own[0], 0.65 / 2.297, 0.5 / 19);
  EXPECT_NEAR(own[1], 1.049 / 5.176, 0.5 / 42);
  EXPECT_EQ(own[2], 0.0f);
  EXPECT_TRUE(std::isnan(own[3]));  // off the grid: the map says nothing
  // O^ (tau^'s headings) says nothing of the turned knot; its own pose does.
  EXPECT_EQ(collision::collision_density(m, c.grid, knots)[1], 0.0f);
  // One channel for every step reads the same as sixteen equal ones; a channel count that
  // is neither 1 nor the steps is refused.
  Tensor one({1, 1, c.grid.rows, c.grid.cols}, 0.0f);
  for (int r = 0; r < c.grid.rows; ++r)
    for (int col = 0; col < c.grid.cols; ++col) one.at(0, 0, r, col) = m.non_drivable.at(0, 3, r, col);
  const auto broadcast = collision::footprint_overlap(one, c.grid, knots, 16);
  ASSERT_EQ(broadcast.size(), own.size());
  for (std::size_t k = 0; k + 1 < own.size(); ++k) EXPECT_EQ(broadcast[k], own[k]) << k;
  EXPECT_THROW(collision::footprint_overlap(Tensor({1, 3, c.grid.rows, c.grid.cols}, 0.0f), c.grid, knots, 16), std::invalid_argument);
}

TEST(SyntheticProblems, DeterministicAndWellFormed) {
  ops::CollisionOps ops{ops::ComputeDevice()};
  ops::RasterOp raster{ops::ComputeDevice()};
  const auto a = eval::make_synthetic_case(5, raster, ops);
  const auto b = eval::make_synthetic_case(5, raster, ops);
  ASSERT_EQ(a.problem.steps(), 16);
  EXPECT_TRUE(solver::validate(a.problem).empty()) << solver::validate(a.problem);
  EXPECT_EQ(a.description, b.description);
  for (int t = 0; t < 16; ++t) {
    ASSERT_EQ(a.problem.collision[static_cast<std::size_t>(t)].size(), b.problem.collision[static_cast<std::size_t>(t)].size());
    EXPECT_EQ(a.problem.heatmap[static_cast<std::size_t>(t)].size(), static_cast<std::size_t>(collision::CollisionMapConfig{}.heatmap_points));
  }
  EXPECT_EQ(a.problem.reference[3].x, b.problem.reference[3].x);
}

}  // namespace
}  // namespace hoplan

namespace hoplan {
namespace {

// tau^ into trouble, through the real collision map: the post-solver's plan must come
// out with every knot's collision density below the threshold.
struct Trouble {
  eval::SyntheticCase c;
  solver::Result r;
  std::vector<float> before, after;
};
Trouble solve_trouble(const eval::SyntheticScene& scene) {
  ops::CollisionOps ops{ops::ComputeDevice()};
  ops::RasterOp raster{ops::ComputeDevice()};
  collision::CollisionMapConfig config;
  config.grid = planners::kCollisionGrid;
  Trouble t{eval::make_case(scene, raster, ops, config), {}, {}, {}};
  solver::SolverOptions o;
  o.time_limit = 10.0;  // sanitizer builds are ~10x slower: the 50 ms cap would stop Ipopt early
  t.r = solver::solve(t.c.problem, o);
  t.before = collision::collision_density(t.c.map, config.grid, t.r.initial_guess.states);
  t.after = collision::collision_density(t.c.map, config.grid, t.r.trajectory.states);
  return t;
}
float worst(const std::vector<float>& v) { return *std::max_element(v.begin(), v.end()); }

TEST(PostSolverOnTheMap, TauThroughAParkedCarComesOutClear) {
  eval::SyntheticScene s;
  s.speed = 8.0, s.obstacle = true, s.obstacle_s = 28.0, s.tau_noise = 0.0;
  const Trouble t = solve_trouble(s);
  ASSERT_EQ(t.r.status, solver::Status::Solved) << t.r.message;
  EXPECT_GE(worst(t.before), 0.5f) << "tau^ should run through the car";
  EXPECT_LT(worst(t.after), collision::CollisionMapConfig{}.collision_threshold);
}

TEST(PostSolverOnTheMap, TauOffTheRoadEdgeComesOutClear) {
  eval::SyntheticScene s;
  s.speed = 10.0, s.tau_drift = 0.06, s.tau_noise = 0.0;  // 4.8 m left of the lane at 80 m: past the edge
  const Trouble t = solve_trouble(s);
  ASSERT_EQ(t.r.status, solver::Status::Solved) << t.r.message;
  EXPECT_GE(worst(t.before), 0.5f);
  EXPECT_LT(worst(t.after), collision::CollisionMapConfig{}.collision_threshold);
}

TEST(PostSolverOnTheMap, TauIntoASlowerLeadComesOutClear) {
  eval::SyntheticScene s;
  s.speed = 10.0, s.obstacle = true, s.obstacle_moves = true, s.obstacle_s = 18.0, s.obstacle_v = 2.0, s.tau_noise = 0.0;
  const Trouble t = solve_trouble(s);
  ASSERT_EQ(t.r.status, solver::Status::Solved) << t.r.message;
  EXPECT_GE(worst(t.before), 0.5f);
  EXPECT_LT(worst(t.after), collision::CollisionMapConfig{}.collision_threshold);
}

TEST(PostSolverOnTheMap, AClearTauStaysNearlyUnchanged) {
  // Free road, tau^ in the lane: nothing collides, and the plan stays in its lane. (It
  // moves up to ~0.4 m away from the road's edge, 0.6 m from the footprint: sigma_o
  // sees the edge's collision region from there; a margin, by design.)
  eval::SyntheticScene s;
  s.speed = 10.0, s.tau_noise = 0.0;
  const Trouble t = solve_trouble(s);
  EXPECT_LT(worst(t.before), 0.1f);
  EXPECT_LT(worst(t.after), 0.1f);
  for (std::size_t k = 1; k < t.r.trajectory.states.size(); ++k)
    EXPECT_NEAR(t.r.trajectory.states[k].y, t.r.initial_guess.states[k].y, 0.5) << "knot " << k;
}

}  // namespace
}  // namespace hoplan
