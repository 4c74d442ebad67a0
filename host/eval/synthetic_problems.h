#pragma once
// Post-solver problems from synthetic scenes, through the real collision-map pipeline:
// a two-lane road (drivable area) on a gentle arc, sometimes a parked or slow car in
// the ego lane ahead (static or agent occupancy), an expert path that changes lane
// around it, a network-like tau^ (the expert with noise, sometimes ignoring the car)
// and a heatmap of Gaussians around the expert's future positions. Deterministic per seed.
#include <cstdint>

#include "host/collision/collision_map.h"

namespace hoplan::eval {

struct SyntheticCase {
  solver::Problem problem;
  collision::CollisionMap map;
  double map_seconds = 0;  // time of steps 1-5 (static rasters, merge, footprints, conv, selection)
  std::string description;
};

// What a synthetic scene is made of (make_synthetic_case draws one per seed).
struct SyntheticScene {
  double curvature = 0.0;      // of the road, 1/m
  double speed = 10.0;         // the ego's, m/s
  bool obstacle = false;       // a car in the ego lane ahead
  bool obstacle_moves = false; // ... driving slowly (agent occupancy) instead of parked (static)
  double obstacle_s = 30.0, obstacle_v = 0.0, obstacle_lateral = 0.0;  // m, m/s, m
  bool tau_ignores = true;     // tau^ keeps the lane (through the car) instead of following the expert
  double tau_drift = 0.0;      // tau^'s lateral drift, m per m driven (> 0: toward the left road edge)
  double tau_noise = 0.25;     // m, per knot
  std::uint32_t noise_seed = 0;
};

SyntheticCase make_case(const SyntheticScene& scene, ops::RasterOp& raster, ops::CollisionOps& ops,
                        const collision::CollisionMapConfig& config = {});
SyntheticCase make_synthetic_case(std::uint32_t seed, ops::RasterOp& raster, ops::CollisionOps& ops,
                                  const collision::CollisionMapConfig& config = {});

}  // namespace hoplan::eval
