#include "host/report/plan_picture.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "host/report/raster_image.h"
#include "kernels/grid.h"

namespace hoplan::report {

std::vector<scene::Point> heatmap_peaks(const Tensor& heatmap) {
  const Shape& s = heatmap.shape();
  const kernels::GridSpec& g = kernels::kHeatmapGrid;
  if (s[0] != 1 || s[2] != g.rows || s[3] != g.cols) throw std::invalid_argument("heatmap_peaks: expected [1, T, 448, 448], got " + shape_string(s));
  std::vector<scene::Point> peaks;
  const std::size_t plane = static_cast<std::size_t>(g.rows) * static_cast<std::size_t>(g.cols);
  for (int t = 0; t < s[1]; ++t) {
    const float* h = heatmap.data() + static_cast<std::size_t>(t) * plane;
    const std::size_t best = static_cast<std::size_t>(std::max_element(h, h + plane) - h);
    const kernels::Vec2 c = g.pixel_center(static_cast<int>(best) / g.cols, static_cast<int>(best) % g.cols);
    peaks.push_back({c.x, c.y});
  }
  return peaks;
}

RgbImage plan_picture(const Tensor& raster, const Tensor& trajectory, const Tensor& heatmap, const std::vector<scene::Pose>& expert) {
  const RgbImage full = raster_picture(raster);
  const kernels::GridSpec& g = kernels::kHeatmapGrid;  // the 2x composite's pixels
  RgbImage img(g.cols, g.rows);
  for (int y = 0; y < g.rows; ++y)
    for (int x = 0; x < g.cols; ++x) std::copy_n(const_cast<RgbImage&>(full).at(x, y), 3, img.at(x, y));
  const std::size_t plane = static_cast<std::size_t>(g.rows) * static_cast<std::size_t>(g.cols);
  const int steps = heatmap.shape()[1];
  for (int y = 0; y < g.rows; ++y) {
    for (int x = 0; x < g.cols; ++x) {
      float m = 0;
      for (int t = 0; t < steps; ++t) m = std::max(m, heatmap.data()[static_cast<std::size_t>(t) * plane + static_cast<std::size_t>(y * g.cols + x)]);
      const double a = std::clamp(static_cast<double>(m), 0.0, 1.0) * 0.8;
      std::uint8_t* p = img.at(x, y);
      const double glow[3] = {255, 220, 40};
      for (int k = 0; k < 3; ++k) p[k] = static_cast<std::uint8_t>(p[k] * (1 - a) + glow[k] * a);
    }
  }
  auto pixel = [&](scene::Point q, int& x, int& y) {
    const kernels::Vec2 uv = g.to_pixel({q.x, q.y});
    x = static_cast<int>(std::floor(uv.x));
    y = static_cast<int>(std::floor(uv.y));
  };
  auto dot = [&](scene::Point q, int r, std::array<std::uint8_t, 3> c) {
    int x, y;
    pixel(q, x, y);
    for (int dy = -r; dy <= r; ++dy)
      for (int dx = -r; dx <= r; ++dx)
        if (dx * dx + dy * dy <= r * r && x + dx >= 0 && y + dy >= 0 && x + dx < img.width && y + dy < img.height)
          std::copy(c.begin(), c.end(), img.at(x + dx, y + dy));
  };
  auto line = [&](scene::Point a, scene::Point b, std::array<std::uint8_t, 3> c) {
    const int n = static_cast<int>(scene::distance(a, b) / g.resolution) + 1;
    for (int i = 0; i <= n; ++i) dot(a + (static_cast<double>(i) / n) * (b - a), 1, c);
  };
  for (const scene::Pose& e : expert) dot(e.point(), 3, {255, 255, 255});
  scene::Point prev{0, 0};
  for (int t = 0; t < steps; ++t) {
    const scene::Point p{trajectory.data()[3 * t], trajectory.data()[3 * t + 1]};
    line(prev, p, {230, 40, 200});
    prev = p;
  }
  for (int t = 0; t < steps; ++t) dot({trajectory.data()[3 * t], trajectory.data()[3 * t + 1]}, 3, {230, 40, 200});
  for (const scene::Point& q : heatmap_peaks(heatmap)) {
    int x, y;
    pixel(q, x, y);
    for (int d = -4; d <= 4; ++d) {
      for (auto [px, py] : {std::pair{x + d, y}, std::pair{x, y + d}})
        if (px >= 0 && py >= 0 && px < img.width && py < img.height) {
          std::uint8_t* p = img.at(px, py);
          p[0] = 40, p[1] = 230, p[2] = 255;
        }
    }
  }
  return img;
}

}  // namespace hoplan::report
