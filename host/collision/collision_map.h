#pragma once
// The collision-avoidance map of the paper, as numbered steps:
//   1. rasterize the drivable area and the static objects (raster kernel),
//   2. merge them with the agent occupancy: O_nd[t] = max(O_agent[t], O_static, 1 - O_drivable),
//   3. draw the ego footprint W(psi^_t) at each predicted heading,
//   4. group-convolve: O^[t] = W(psi^_t) * O_nd[t] (the footprint's overlap fraction),
//   5. select the S_o pixels of O^[t] >= theta_o nearest to tau^_t and the S_h highest
//      heatmap pixels of H[t]: the post-solver's collision and heatmap points.
// Every step runs on the ComputeDevice of the CollisionOps given (CPU or GL).
#include <span>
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
  // S_o: 128 of 0.5 m pixels reach ~3.2 m around tau^_t, past the half-width of a car's
  // collision region (car + ego footprint, ~4.3 m wide), so a knot inside one sees its
  // free side; the solver's Gaussians only know the pixels selected (host/solver/problem.h).
  int collision_points = 128;
  int heatmap_points = 20;  // S_h: the heatmap's peak region (40 costs Ipopt iterations: p99 38 ms vs 24 ms)
  CollisionMapConfig();
};

struct CollisionMap {
  Tensor non_drivable;  // O_nd [1, T, H, W]
  Tensor footprints;    // W [1, T, K, K]
  Tensor overlap;       // O^ [1, T, H, W]
  kernels::PointSelection collision, heatmap;
  // The inputs of steps 3 and 5, per step: the heading W was drawn at and the anchor the
  // nearest selection measured from (tau^'s). Kept with the map they made, and so that a
  // planner step reuses their storage.
  std::vector<double> headings;
  std::vector<kernels::Vec2> anchors;
  // False where a GL build left O_nd, W and O^ on the device (read_maps = false): the three
  // tensors then have their shapes but not this step's values.
  bool maps_on_host = true;
};

// Steps 2-5 from rasters already made. tau: the T predicted poses (x, y, heading) in the
// grid's frame; agent [1, T, H, W], static and drivable [1, 1, H, W], heatmap [1, T, ...].
// On a GL device they go up, steps 2-5 stay on the GPU and only the points come back, with
// the maps too where read_maps says so (on the CPU they are always there).
void build_collision_map(ops::CollisionOps& ops, const CollisionMapConfig& config, const Tensor& agent,
                         const Tensor& static_occupancy, const Tensor& drivable, const Tensor& heatmap,
                         const std::vector<solver::State>& tau, CollisionMap& out, bool read_maps = true);
// GL only: the same from what the ops before left on the device: the agent term [agent_shape]
// and the static and drivable planes in ops.resident(), the heatmap [heatmap_shape] where the
// network left it. Nothing goes up but the footprints' primitives and the anchors.
void build_collision_map_resident(ops::CollisionOps& ops, const CollisionMapConfig& config, const Shape& agent_shape,
                                  const gl::Buffer& heatmap, const Shape& heatmap_shape, const std::vector<solver::State>& tau,
                                  CollisionMap& out, bool read_maps);

// Step 1: drivable-area polygons and static objects (boxes, polygons) as [1, 1, H, W] maps.
// Anti-aliased by default; Hard (pixel centres) leaves no seam between polygons that share an edge.
void rasterize_plane(ops::RasterOp& raster, const kernels::RasterScene& scene, const kernels::GridSpec& grid,
                     Tensor& out, kernels::Coverage coverage = kernels::Coverage::AntiAlias2);
// GL only: the same plane staged in `raster`'s batch (RasterOp::stage), to be sent with the
// batch's other rasters and drawn into a device buffer (ops.resident()'s planes); its index.
std::size_t stage_plane(ops::RasterOp& raster, const kernels::RasterScene& scene, const kernels::GridSpec& grid,
                        kernels::Coverage coverage = kernels::Coverage::AntiAlias2);

// The selections as the solver's per-step point lists: weight = the map's value x the
// pixel's area (m^2) of `grid`, so the solver's sum of normalised Gaussians is the map
// smoothed (host/solver/problem.h).
std::vector<std::vector<solver::WeightedPoint>> to_solver_points(const kernels::PointSelection& s, const kernels::GridSpec& grid);

// How a plan meets the map, knot by knot (knots[1..T] against step t = k - 1; knots[0]
// is the current state and is skipped):
//   density:   O^[t] at the knot's pixel: the fraction of the ego footprint there that
//              is not drivable (>= the collision threshold: in collision)
//   clearance: the distance from the ego footprint (rear axle at the knot, heading
//              psi_k) to the nearest cell with O_nd[t] >= 0.5, capped at `cap` metres
// A knot off the grid gives NaN (the map says nothing there).
std::vector<float> collision_density(const CollisionMap& m, const kernels::GridSpec& grid, const std::vector<solver::State>& knots);
//   footprint_overlap: the fraction of the ego footprint at the knot's own pose (its own
//              heading, not psi^_t) over O_nd[t], sampled on a lattice of a quarter pixel;
//              O^ is built with tau^'s headings, so a plan that lags tau^ through a turn
//              would read a turned footprint on a straight lane there. The planner checks
//              its final plan with this one. Samples off the grid count as free.
std::vector<float> footprint_overlap(const CollisionMap& m, const kernels::GridSpec& grid, const std::vector<solver::State>& knots);
// The same over any non-drivable map [1, T, H, W]; with T = 1 every knot reads that one.
std::vector<float> footprint_overlap(const Tensor& non_drivable, const kernels::GridSpec& grid, std::span<const solver::State> knots,
                                     int steps);
std::vector<double> non_drivable_clearance(const CollisionMap& m, const kernels::GridSpec& grid, const std::vector<solver::State>& knots,
                                           double cap = 5.0);

}  // namespace hoplan::collision
