#include "host/collision/collision_map.h"

#include <algorithm>
#include <cmath>

#include "host/scene/vehicle.h"

namespace hoplan::collision {

CollisionMapConfig::CollisionMapConfig() {
  const auto& v = scene::kPacifica;
  footprint = {v.front_length, v.rear_length, v.width, grid.resolution, 0, kernels::Coverage::AntiAlias4};
}

namespace {

// The plane's primitives all on channel 0, in a scene kept between calls whose point
// lists are recycled (nothing allocated once it has held the largest scene).
const kernels::RasterScene& on_one_channel(const kernels::RasterScene& scene) {
  thread_local kernels::RasterScene one;
  one.recycle();
  for (const auto& p : scene.polygons) {
    std::vector<kernels::Vec2> points = one.take_points();
    points.assign(p.points.begin(), p.points.end());
    one.polygons.push_back({std::move(points), 0, p.value});
  }
  for (const auto& l : scene.polylines) {
    std::vector<kernels::Vec2> points = one.take_points();
    points.assign(l.points.begin(), l.points.end());
    one.polylines.push_back({std::move(points), l.width, 0, l.value});
  }
  for (const auto& b : scene.boxes) one.boxes.push_back({b.center, b.heading, b.length, b.width, 0, b.value});
  return one;
}

void fill_tau_inputs(const std::vector<solver::State>& tau, CollisionMap& out) {
  out.headings.clear();
  out.anchors.clear();
  for (const auto& s : tau) {
    out.headings.push_back(s.heading);
    out.anchors.push_back({s.x, s.y});
  }
}

}  // namespace

void rasterize_plane(ops::RasterOp& raster, const kernels::RasterScene& scene, const kernels::GridSpec& grid,
                     Tensor& out, kernels::Coverage coverage) {
  raster.run(on_one_channel(scene), grid, 1, coverage, out);
}

std::size_t stage_plane(ops::RasterOp& raster, const kernels::RasterScene& scene, const kernels::GridSpec& grid, kernels::Coverage coverage) {
  return raster.stage(on_one_channel(scene), grid, 1, coverage);
}

void build_collision_map(ops::CollisionOps& ops, const CollisionMapConfig& c, const Tensor& agent,
                         const Tensor& static_occupancy, const Tensor& drivable, const Tensor& heatmap,
                         const std::vector<solver::State>& tau, CollisionMap& out, bool read_maps) {
  // The inputs of 3 and 5: tau^'s headings and positions.
  fill_tau_inputs(tau, out);
  // 2. merge, 3. footprints at the predicted headings, 4. group convolution, 5. the
  // collision points nearest tau^ (one chain: on a GPU it stays there)
  ops.collision_chain(agent, static_occupancy, drivable, out.headings, c.footprint, c.grid, out.anchors, c.collision_threshold,
                      c.collision_points, read_maps, {out.non_drivable, out.footprints, out.overlap}, out.collision);
  out.maps_on_host = read_maps || !ops.device().uses_gl();
  // 5. the heatmap's peak points
  ops.select_top(heatmap, c.heatmap_grid, c.heatmap_points, out.heatmap);
}

void build_collision_map_resident(ops::CollisionOps& ops, const CollisionMapConfig& c, const Shape& agent_shape, const gl::Buffer& heatmap,
                                  const Shape& heatmap_shape, const std::vector<solver::State>& tau, CollisionMap& out, bool read_maps) {
  fill_tau_inputs(tau, out);
  // The heatmap's top points come back with the collision points, in one read-back.
  const ops::CollisionOps::TopRequest top{&heatmap, heatmap_shape, c.heatmap_grid, c.heatmap_points, &out.heatmap};
  ops.collision_chain_resident(agent_shape, out.headings, c.footprint, c.grid, out.anchors, c.collision_threshold, c.collision_points,
                               read_maps, {out.non_drivable, out.footprints, out.overlap}, out.collision, &top);
  out.maps_on_host = read_maps;
}

std::vector<std::vector<solver::WeightedPoint>> to_solver_points(const kernels::PointSelection& s, const kernels::GridSpec& grid) {
  const double area = grid.resolution * grid.resolution;
  std::vector<std::vector<solver::WeightedPoint>> out(static_cast<std::size_t>(s.steps));
  for (int t = 0; t < s.steps; ++t) {
    for (const auto& p : s.step(t)) out[static_cast<std::size_t>(t)].push_back({p.position.x, p.position.y, p.weight * area});
  }
  return out;
}

std::vector<float> collision_density(const CollisionMap& m, const kernels::GridSpec& grid, const std::vector<solver::State>& knots) {
  std::vector<float> out;
  const int steps = m.overlap.shape()[1];
  for (std::size_t k = 1; k < knots.size() && static_cast<int>(k) <= steps; ++k) {
    int r = 0, c = 0;
    out.push_back(grid.pixel_of({knots[k].x, knots[k].y}, r, c) ? m.overlap.at(0, static_cast<int>(k) - 1, r, c) : NAN);
  }
  return out;
}

std::vector<float> footprint_overlap(const CollisionMap& m, const kernels::GridSpec& grid, const std::vector<solver::State>& knots) {
  return footprint_overlap(m.non_drivable, grid, knots, m.non_drivable.shape()[1]);
}

std::vector<float> footprint_overlap(const Tensor& non_drivable, const kernels::GridSpec& grid, std::span<const solver::State> knots,
                                     int steps) {
  const auto& v = scene::kPacifica;
  const int channels = non_drivable.shape()[1];
  if (channels != 1 && channels != steps)
    throw std::invalid_argument("footprint_overlap: the map has " + std::to_string(channels) + " channels for " + std::to_string(steps) +
                                " steps");
  const double step = 0.25 * grid.resolution;
  const int nx = static_cast<int>(std::ceil(v.length() / step)), ny = static_cast<int>(std::ceil(v.width / step));
  std::vector<float> out;
  for (std::size_t k = 1; k < knots.size() && static_cast<int>(k) <= steps; ++k) {
    const solver::State& s = knots[k];
    int r = 0, c = 0;
    if (!grid.pixel_of({s.x, s.y}, r, c)) {
      out.push_back(NAN);
      continue;
    }
    const double cs = std::cos(s.heading), sn = std::sin(s.heading);
    double sum = 0.0;
    int count = 0;
    for (int i = 0; i < nx; ++i)
      for (int j = 0; j < ny; ++j) {
        // Lattice cell centres over the rectangle, in the footprint's frame (rear axle origin).
        const double lx = -v.rear_length + (i + 0.5) * v.length() / nx, ly = -0.5 * v.width + (j + 0.5) * v.width / ny;
        ++count;
        if (grid.pixel_of({s.x + cs * lx - sn * ly, s.y + sn * lx + cs * ly}, r, c))
          sum += non_drivable.at(0, channels == 1 ? 0 : static_cast<int>(k) - 1, r, c);
      }
    out.push_back(static_cast<float>(sum / count));
  }
  return out;
}

std::vector<double> non_drivable_clearance(const CollisionMap& m, const kernels::GridSpec& grid, const std::vector<solver::State>& knots,
                                           double cap) {
  const auto& v = scene::kPacifica;
  std::vector<double> out;
  const int steps = m.non_drivable.shape()[1];
  const int reach = static_cast<int>(std::ceil((cap + v.front_length + v.width) / grid.resolution));
  for (std::size_t k = 1; k < knots.size() && static_cast<int>(k) <= steps; ++k) {
    const solver::State& s = knots[k];
    const double c = std::cos(s.heading), sn = std::sin(s.heading);
    int r0 = 0, c0 = 0;
    double best = cap;
    if (!grid.pixel_of({s.x, s.y}, r0, c0)) {
      out.push_back(NAN);
      continue;
    }
    for (int r = std::max(0, r0 - reach); r < std::min(grid.rows, r0 + reach + 1); ++r)
      for (int col = std::max(0, c0 - reach); col < std::min(grid.cols, c0 + reach + 1); ++col) {
        if (m.non_drivable.at(0, static_cast<int>(k) - 1, r, col) < 0.5f) continue;
        // The cell centre in the footprint's frame, then its distance to the rectangle.
        const kernels::Vec2 q = grid.pixel_center(r, col);
        const double lx = c * (q.x - s.x) + sn * (q.y - s.y), ly = -sn * (q.x - s.x) + c * (q.y - s.y);
        const double dx = std::max({-v.rear_length - lx, lx - v.front_length, 0.0});
        const double dy = std::max(std::abs(ly) - 0.5 * v.width, 0.0);
        best = std::min(best, std::hypot(dx, dy));
      }
    out.push_back(best);
  }
  return out;
}

}  // namespace hoplan::collision
