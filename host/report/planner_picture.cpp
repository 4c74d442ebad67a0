#include "host/report/planner_picture.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "kernels/raster.h"

namespace hoplan::report {

namespace {

// The value of map [1, T, rows, cols] at a metre point: max over the steps (or step 0),
// each step divided by `scale[t]` when given.
float sample(const Tensor* map, const kernels::GridSpec& g, kernels::Vec2 p, bool max_over_steps, const std::vector<float>* scale = nullptr) {
  int r = 0, c = 0;
  if (!map || !g.pixel_of(p, r, c)) return 0.0f;
  float v = 0.0f;
  const int steps = max_over_steps ? map->shape()[1] : 1;
  for (int t = 0; t < steps; ++t) v = std::max(v, map->at(0, t, r, c) / (scale ? (*scale)[static_cast<std::size_t>(t)] : 1.0f));
  return v;
}

void blend(double rgb[3], const double colour[3], double alpha) {
  alpha = std::clamp(alpha, 0.0, 1.0);
  for (int k = 0; k < 3; ++k) rgb[k] = rgb[k] * (1 - alpha) + colour[k] * alpha;
}

}  // namespace

RgbImage planner_step_picture(const PlannerStepView& v, double res) {
  if (!v.raster || !v.non_drivable || !v.overlap || !v.heatmap) throw std::invalid_argument("planner_step_picture: a map is missing");
  const kernels::GridSpec& cg = v.collision_grid;
  const int rows = static_cast<int>(std::lround(cg.rows * cg.resolution / res));
  const int cols = static_cast<int>(std::lround(cg.cols * cg.resolution / res));
  const kernels::GridSpec pic{rows, cols, res, cg.center_x, cg.center_y};

  // The lines and dots, through the raster kernel (anti-aliased).
  enum { kTauLine, kTau, kPlan, kChannels };
  kernels::RasterScene scene;
  kernels::RasterPolyline line{{{0.0, 0.0}}, 2 * res, kTauLine, 1.0f};
  for (const auto& s : v.tau) {
    line.points.push_back({s.x, s.y});
    scene.boxes.push_back({{s.x, s.y}, 0.0, 1.2, 1.2, kTau, 1.0f});
  }
  scene.polylines.push_back(line);
  for (const auto& s : v.plan) scene.boxes.push_back({{s.x, s.y}, s.heading, 1.0, 1.0, kPlan, 1.0f});
  std::vector<float> marks(static_cast<std::size_t>(kChannels) * rows * cols, 0.0f);
  kernels::rasterize_cpu(kernels::prepare_raster(scene, pic, kChannels, kernels::Coverage::AntiAlias2), {marks.data(), {1, kChannels, rows, cols}});

  const double off_road[3] = {0.06, 0.06, 0.08}, road[3] = {0.32, 0.32, 0.34}, route[3] = {0.30, 0.36, 0.52};
  const double objects[3] = {0.35, 0.6, 1.0}, ego[3] = {1.0, 1.0, 1.0}, yellow[3] = {1.0, 0.85, 0.1}, red[3] = {0.95, 0.15, 0.15};
  const double grey[3] = {0.72, 0.72, 0.72}, green[3] = {0.15, 0.95, 0.3};
  const std::size_t plane = static_cast<std::size_t>(rows) * cols;
  // Each step's heatmap relative to its own peak: a sigmoid output's peak may be far below 1.
  std::vector<float> peak(static_cast<std::size_t>(v.heatmap->shape()[1]), 1e-6f);
  const std::size_t heat_plane = static_cast<std::size_t>(v.heatmap->shape()[2]) * static_cast<std::size_t>(v.heatmap->shape()[3]);
  for (std::size_t t = 0; t < peak.size(); ++t)
    for (std::size_t i = 0; i < heat_plane; ++i) peak[t] = std::max(peak[t], v.heatmap->data()[t * heat_plane + i]);
  RgbImage img(cols, rows);
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) {
      const kernels::Vec2 p = pic.pixel_center(y, x);
      double rgb[3] = {off_road[0], off_road[1], off_road[2]};
      const double drivable = 1.0 - sample(v.non_drivable, cg, p, false);
      blend(rgb, road, drivable);
      int rr = 0, rc = 0;
      if (v.raster_grid.pixel_of(p, rr, rc)) {
        blend(rgb, route, 0.5 * v.raster->at(0, 4, rr, rc));
        blend(rgb, objects, v.raster->at(0, 1, rr, rc));
        blend(rgb, ego, v.raster->at(0, 0, rr, rc));
      }
      // The collision region on the road (off the road it is everywhere, and left dark).
      const float o = sample(v.overlap, cg, p, true);
      if (o >= v.collision_threshold && drivable > 0.5) blend(rgb, yellow, 0.25 + 0.5 * o);
      blend(rgb, red, 1.25 * (sample(v.heatmap, v.heatmap_grid, p, true, &peak) - 0.2));  // the lowest fifth left out
      const std::size_t i = static_cast<std::size_t>(y) * cols + x;
      blend(rgb, grey, 0.7 * std::max(marks[kTauLine * plane + i], marks[kTau * plane + i]));
      blend(rgb, green, marks[kPlan * plane + i]);
      std::uint8_t* px = img.at(x, y);
      for (int k = 0; k < 3; ++k) px[k] = static_cast<std::uint8_t>(std::clamp(rgb[k], 0.0, 1.0) * 255 + 0.5);
    }
  }
  return img;
}

}  // namespace hoplan::report
