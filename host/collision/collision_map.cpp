#include "host/collision/collision_map.h"

#include "host/scene/vehicle.h"

namespace hoplan::collision {

CollisionMapConfig::CollisionMapConfig() {
  const auto& v = scene::kPacifica;
  footprint = {v.front_length, v.rear_length, v.width, grid.resolution, 0, kernels::Coverage::AntiAlias4};
}

void rasterize_plane(ops::RasterOp& raster, const kernels::RasterScene& scene, const kernels::GridSpec& grid,
                     Tensor& out, kernels::Coverage coverage) {
  kernels::RasterScene one = scene;
  for (auto& p : one.polygons) p.channel = 0;
  for (auto& l : one.polylines) l.channel = 0;
  for (auto& b : one.boxes) b.channel = 0;
  raster.run(one, grid, 1, coverage, out);
}

void build_collision_map(ops::CollisionOps& ops, const CollisionMapConfig& c, const Tensor& agent,
                         const Tensor& static_occupancy, const Tensor& drivable, const Tensor& heatmap,
                         const std::vector<solver::State>& tau, CollisionMap& out) {
  // 2. merge
  ops.merge(agent, static_occupancy, drivable, out.non_drivable);
  // 3. footprints at the predicted headings
  std::vector<double> headings;
  std::vector<kernels::Vec2> anchors;
  for (const auto& s : tau) {
    headings.push_back(s.heading);
    anchors.push_back({s.x, s.y});
  }
  ops.footprints(headings, c.footprint, out.footprints);
  // 4. group convolution
  ops.group_conv(out.non_drivable, out.footprints, out.overlap);
  // 5. point selection
  ops.select_nearest(out.overlap, c.grid, anchors, c.collision_threshold, c.collision_points, out.collision);
  ops.select_top(heatmap, c.heatmap_grid, c.heatmap_points, out.heatmap);
}

std::vector<std::vector<solver::WeightedPoint>> to_solver_points(const kernels::PointSelection& s) {
  std::vector<std::vector<solver::WeightedPoint>> out(static_cast<std::size_t>(s.steps));
  for (int t = 0; t < s.steps; ++t) {
    for (const auto& p : s.step(t)) out[static_cast<std::size_t>(t)].push_back({p.position.x, p.position.y, p.weight});
  }
  return out;
}

}  // namespace hoplan::collision
