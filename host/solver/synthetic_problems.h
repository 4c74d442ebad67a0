#pragma once
// Post-solver problems from synthetic scenes, through the real collision-map pipeline:
// a two-lane road (drivable area) on a gentle arc, sometimes a parked or slow car in
// the ego lane ahead (static or agent occupancy), an expert path that changes lane
// around it, a network-like tau^ (the expert with noise, sometimes ignoring the car)
// and a heatmap of Gaussians around the expert's future positions. Deterministic per seed.
#include <cstdint>

#include "host/collision/collision_map.h"

namespace hoplan::solver {

struct SyntheticCase {
  Problem problem;
  collision::CollisionMap map;
  double map_seconds = 0;  // time of steps 1-5 (static rasters, merge, footprints, conv, selection)
  std::string description;
};

SyntheticCase make_synthetic_case(std::uint32_t seed, ops::RasterOp& raster, ops::CollisionOps& ops,
                                  const collision::CollisionMapConfig& config = {});

}  // namespace hoplan::solver
