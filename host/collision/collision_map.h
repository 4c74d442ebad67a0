#pragma once
// The collision-avoidance map of the paper, as numbered steps:
//   1. rasterize the drivable area and the static objects (raster kernel),
//   2. merge them with the agent occupancy: O_nd[t] = max(O_agent[t], O_static, 1 - O_drivable),
//   3. draw the ego footprint W(psi^_t) at each predicted heading,
//   4. group-convolve: O^[t] = W(psi^_t) * O_nd[t] (the footprint's overlap fraction),
//   5. select the S_o pixels of O^[t] >= theta_o nearest to tau^_t and the S_h highest
//      heatmap pixels of H[t]: the post-solver's collision and heatmap points.
// Every step runs on the ComputeDevice of the CollisionOps given (CPU or GL).
#include <vector>

#include "host/ops/collision_ops.h"
#include "host/ops/raster_op.h"
#include "host/solver/problem.h"

namespace hoplan::collision {

struct CollisionMapConfig {
  kernels::GridSpec grid = kernels::kRasterGrid;           // occupancy grid (0.5 m/px)
  kernels::GridSpec heatmap_grid = kernels::kHeatmapGrid;  // heatmap grid (0.25 m/px)
  kernels::FootprintSpec footprint;                        // default: the Pacifica at grid resolution
  float collision_threshold = 0.1f;                        // theta_o: overlap fraction that counts as a collision
  int collision_points = 40;                               // S_o
  int heatmap_points = 40;                                 // S_h
  CollisionMapConfig();
};

struct CollisionMap {
  Tensor non_drivable;  // O_nd [1, T, H, W]
  Tensor footprints;    // W [1, T, K, K]
  Tensor overlap;       // O^ [1, T, H, W]
  kernels::PointSelection collision, heatmap;
};

// Steps 2-5 from rasters already made. tau: the T predicted poses (x, y, heading) in the
// grid's frame; agent [1, T, H, W], static and drivable [1, 1, H, W], heatmap [1, T, ...].
void build_collision_map(ops::CollisionOps& ops, const CollisionMapConfig& config, const Tensor& agent,
                         const Tensor& static_occupancy, const Tensor& drivable, const Tensor& heatmap,
                         const std::vector<solver::State>& tau, CollisionMap& out);

// Step 1: drivable-area polygons and static objects (boxes, polygons) as [1, 1, H, W] maps.
// Anti-aliased by default; Hard (pixel centres) leaves no seam between polygons that share an edge.
void rasterize_plane(ops::RasterOp& raster, const kernels::RasterScene& scene, const kernels::GridSpec& grid,
                     Tensor& out, kernels::Coverage coverage = kernels::Coverage::AntiAlias2);

// The selections as the solver's per-step point lists.
std::vector<std::vector<solver::WeightedPoint>> to_solver_points(const kernels::PointSelection& s);

}  // namespace hoplan::collision
