#include "host/report/solver_picture.h"

#include <algorithm>
#include <cmath>

#include "kernels/raster.h"

namespace hoplan::report {

RgbImage solver_picture(const solver::Problem& p, const solver::Result& r, int max_side_px) {
  // Extent: every point and knot, with a margin.
  double x0 = p.initial.x, x1 = x0, y0 = p.initial.y, y1 = y0;
  auto grow = [&](double x, double y) {
    x0 = std::min(x0, x);
    x1 = std::max(x1, x);
    y0 = std::min(y0, y);
    y1 = std::max(y1, y);
  };
  for (const auto& s : p.reference) grow(s.x, s.y);
  for (const auto& s : r.trajectory.states) grow(s.x, s.y);
  for (const auto& list : p.collision)
    for (const auto& q : list) grow(q.x, q.y);
  for (const auto& list : p.heatmap)
    for (const auto& q : list) grow(q.x, q.y);
  const double margin = 3.0;
  x0 -= margin, x1 += margin, y0 -= margin, y1 += margin;
  const double res = std::max(x1 - x0, y1 - y0) / max_side_px;
  const int rows = std::max(1, static_cast<int>(std::ceil((x1 - x0) / res)));
  const int cols = std::max(1, static_cast<int>(std::ceil((y1 - y0) / res)));
  const kernels::GridSpec grid{rows, cols, res, 0.5 * (x0 + x1), 0.5 * (y0 + y1)};

  enum { kHeat, kCollision, kInitial, kFinal, kChannels };
  kernels::RasterScene scene;
  const double dot = 5 * res;
  auto dots = [&](double x, double y, int channel, double size, float value = 1.0f) {
    scene.boxes.push_back({{x, y}, 0.0, size, size, channel, value});
  };
  for (const auto& list : p.heatmap)
    for (const auto& q : list) dots(q.x, q.y, kHeat, dot, static_cast<float>(std::clamp(q.weight, 0.3, 1.0)));
  for (const auto& list : p.collision)
    for (const auto& q : list) dots(q.x, q.y, kCollision, dot, static_cast<float>(std::clamp(q.weight, 0.3, 1.0)));
  kernels::RasterPolyline initial{{}, 2 * res, kInitial, 0.6f};
  for (const auto& s : r.initial_guess.states) {
    initial.points.push_back({s.x, s.y});
    dots(s.x, s.y, kInitial, 1.6 * dot, 0.8f);
  }
  scene.polylines.push_back(initial);
  for (const auto& s : r.trajectory.states) dots(s.x, s.y, kFinal, 1.6 * dot);

  const kernels::PreparedRaster prepared = kernels::prepare_raster(scene, grid, kChannels, kernels::Coverage::AntiAlias2);
  std::vector<float> data(static_cast<std::size_t>(kChannels) * rows * cols, 0.0f);
  kernels::rasterize_cpu(prepared, {data.data(), {1, kChannels, rows, cols}});

  RgbImage img(cols, rows);
  const double colours[kChannels][3] = {{0.95, 0.2, 0.2}, {1.0, 0.85, 0.1}, {0.6, 0.6, 0.6}, {0.15, 0.9, 0.3}};
  const int order[] = {kInitial, kHeat, kCollision, kFinal};
  const std::size_t plane = static_cast<std::size_t>(rows) * cols;
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) {
      double rgb[3] = {0.07, 0.07, 0.09};
      // A 1 m grid, faintly, so distances can be read.
      const kernels::Vec2 c = grid.pixel_center(y, x);
      if (std::abs(c.x - std::round(c.x)) < 0.5 * res || std::abs(c.y - std::round(c.y)) < 0.5 * res) {
        for (double& v : rgb) v = 0.12;
      }
      for (int ch : order) {
        const double a = std::clamp<double>(data[static_cast<std::size_t>(ch) * plane + static_cast<std::size_t>(y) * cols + x], 0.0, 1.0);
        for (int k = 0; k < 3; ++k) rgb[k] = rgb[k] * (1 - a) + colours[ch][k] * a;
      }
      std::uint8_t* px = img.at(x, y);
      for (int k = 0; k < 3; ++k) px[k] = static_cast<std::uint8_t>(std::clamp(rgb[k], 0.0, 1.0) * 255 + 0.5);
    }
  }
  return img;
}

}  // namespace hoplan::report
