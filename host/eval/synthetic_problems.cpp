#include "host/eval/synthetic_problems.h"

#include <chrono>
#include <cmath>
#include <random>

namespace hoplan::eval {

// Built of the solver's types throughout.
using namespace hoplan::solver;
namespace {

constexpr int kSteps = 16;
constexpr double kDt = 0.5;
constexpr double kLane = 3.5;

// A point and heading at arc length s along a circle of curvature c from the origin.
State on_arc(double s, double c, double lateral) {
  double x, y, psi = c * s;
  if (std::abs(c) < 1e-9) {
    x = s;
    y = 0;
  } else {
    x = std::sin(c * s) / c;
    y = (1 - std::cos(c * s)) / c;
  }
  return {x - lateral * std::sin(psi), y + lateral * std::cos(psi), psi, 0};
}

}  // namespace

SyntheticCase make_synthetic_case(std::uint32_t seed, ops::RasterOp& raster, ops::CollisionOps& ops,
                                  const collision::CollisionMapConfig& config) {
  std::mt19937 rng(seed);
  auto uni = [&](double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); };
  SyntheticScene sc;
  sc.curvature = uni(-0.01, 0.01);
  sc.speed = uni(3.0, 15.0);
  sc.obstacle = uni(0, 1) < 0.6;
  sc.obstacle_moves = sc.obstacle && uni(0, 1) < 0.4;
  sc.obstacle_s = uni(15.0, 45.0);
  sc.obstacle_v = sc.obstacle_moves ? uni(0.5, 3.0) : 0.0;
  sc.tau_ignores = uni(0, 1) < 0.5;
  sc.obstacle_lateral = sc.obstacle && !sc.obstacle_moves ? uni(-0.3, 0.3) : 0.0;
  sc.noise_seed = static_cast<std::uint32_t>(rng());
  return make_case(sc, raster, ops, config);
}

SyntheticCase make_case(const SyntheticScene& sc, ops::RasterOp& raster, ops::CollisionOps& ops,
                        const collision::CollisionMapConfig& config) {
  std::mt19937 rng(sc.noise_seed);
  auto uni = [&](double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); };
  SyntheticCase out;
  const double curvature = sc.curvature, speed = sc.speed;
  const bool obstacle = sc.obstacle, obstacle_moves = sc.obstacle && sc.obstacle_moves, tau_ignores = sc.tau_ignores;
  const double obstacle_s = sc.obstacle_s, obstacle_v = obstacle_moves ? sc.obstacle_v : 0.0;

  // 1. Drivable area (two lanes: the ego's, and one to its right) and static objects.
  kernels::RasterScene road, statics;
  std::vector<kernels::Vec2> left, right;
  for (int i = 0; i <= 60; ++i) {
    const double s = -60.0 + 240.0 * i / 60;  // beyond an 8 s plan at 15 m/s
    const State a = on_arc(s, curvature, 0.5 * kLane), b = on_arc(s, curvature, -1.5 * kLane);
    left.push_back({a.x, a.y});
    right.push_back({b.x, b.y});
  }
  std::vector<kernels::Vec2> poly = left;
  poly.insert(poly.end(), right.rbegin(), right.rend());
  road.polygons.push_back({poly, 0, 1.0f});
  if (obstacle && !obstacle_moves) {
    const State o = on_arc(obstacle_s, curvature, sc.obstacle_lateral);
    statics.boxes.push_back({{o.x, o.y}, o.heading, 4.7, 2.0, 0, 1.0f});
  }
  Tensor drivable, static_occupancy;
  // Timed: step 1 (these rasters) and steps 2-5 below; not the synthetic stand-ins for
  // the network's outputs (agent occupancy, heatmap) made in between.
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  collision::rasterize_plane(raster, road, config.grid, drivable);
  collision::rasterize_plane(raster, statics, config.grid, static_occupancy);
  const double step1 = std::chrono::duration<double>(Clock::now() - t0).count();

  // Agent occupancy over the horizon: the slow car at its future positions.
  kernels::RasterScene agents;
  if (obstacle_moves) {
    for (int t = 0; t < kSteps; ++t) {
      const State o = on_arc(obstacle_s + obstacle_v * kDt * (t + 1), curvature, 0.0);
      agents.boxes.push_back({{o.x, o.y}, o.heading, 4.7, 2.0, t, 1.0f});
    }
  }
  Tensor agent;
  raster.run(agents, config.grid, kSteps, kernels::Coverage::AntiAlias2, agent);

  // The expert: keeps the lane, or moves to the right lane before the car.
  std::vector<State> expert, tau;
  for (int t = 1; t <= kSteps; ++t) {
    const double s = speed * kDt * t;
    const double shift = obstacle ? -kLane / (1 + std::exp(-(s - (obstacle_s - 12.0)) / 3.0)) : 0.0;
    expert.push_back(on_arc(s, curvature, shift));
  }
  std::normal_distribution<double> noise(0.0, std::max(sc.tau_noise, 1e-12));
  for (int t = 0; t < kSteps; ++t) {
    const double driven = speed * kDt * (t + 1);
    State s = tau_ignores ? on_arc(driven, curvature, sc.tau_drift * driven) : expert[static_cast<std::size_t>(t)];
    s.x += noise(rng);
    s.y += noise(rng);
    tau.push_back(s);
  }
  // Heatmap: a Gaussian (sigma 1 m) around each expert position, 448 x 448 at 0.25 m/px.
  const kernels::GridSpec hg = config.heatmap_grid;
  Tensor heatmap({1, kSteps, hg.rows, hg.cols}, 0.0f);
  for (int t = 0; t < kSteps; ++t) {
    const auto& e = expert[static_cast<std::size_t>(t)];
    int row = 0, col = 0;
    if (!hg.pixel_of({e.x, e.y}, row, col)) continue;
    const int rad = static_cast<int>(3.0 / hg.resolution);
    for (int r = std::max(0, row - rad); r < std::min(hg.rows, row + rad + 1); ++r) {
      for (int c = std::max(0, col - rad); c < std::min(hg.cols, col + rad + 1); ++c) {
        const kernels::Vec2 p = hg.pixel_center(r, c);
        const double d2 = (p.x - e.x) * (p.x - e.x) + (p.y - e.y) * (p.y - e.y);
        heatmap.at(0, t, r, c) = static_cast<float>(std::exp(-0.5 * d2) * (0.8 + 0.2 * uni(0, 1)));
      }
    }
  }
  // 2-5.
  const auto t2 = Clock::now();
  collision::build_collision_map(ops, config, agent, static_occupancy, drivable, heatmap, tau, out.map);
  out.map_seconds = step1 + std::chrono::duration<double>(Clock::now() - t2).count();

  Problem& p = out.problem;
  p.dt = kDt;
  p.initial = {0.0, 0.0, 0.0, speed};
  p.reference = tau;
  p.collision = collision::to_solver_points(out.map.collision, config.grid);
  p.heatmap = collision::to_solver_points(out.map.heatmap, config.heatmap_grid);
  out.description = std::string(obstacle ? (obstacle_moves ? "slow car ahead" : "parked car ahead") : "free road") +
                    (tau_ignores ? ", tau ignores it" : ", tau follows the expert") + (sc.tau_drift > 0 ? ", tau drifts off the road" : "") + ", " +
                    std::to_string(static_cast<int>(speed)) + " m/s";
  return out;
}

}  // namespace hoplan::eval
