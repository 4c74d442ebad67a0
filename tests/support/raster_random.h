#pragma once
// Random raster scenes that hit what breaks rasterizers: concave and self-intersecting
// polygons, vertices exactly on pixel centres and edges, degenerate shapes, primitives
// partly or wholly outside the grid.
#include <cmath>
#include <numbers>

#include "kernels/raster.h"
#include "tests/equivalence/harness.h"

namespace hoplan::testing {

inline kernels::GridSpec random_grid(Random& r, int max_side) {
  kernels::GridSpec g;
  g.rows = r.integer(1, max_side);
  g.cols = r.integer(1, max_side);
  g.resolution = r.chance(0.5) ? 0.5 : r.uniform(0.05, 2.0);
  g.center_x = r.chance(0.5) ? 0.0 : r.uniform(-1e4, 1e4);
  g.center_y = r.chance(0.5) ? 0.0 : r.uniform(-1e4, 1e4);
  return g;
}

// A point near the grid, sometimes exactly on a pixel centre or a pixel corner.
inline kernels::Vec2 random_point(Random& r, const kernels::GridSpec& g, double spread = 1.3) {
  const double hx = 0.5 * g.rows * g.resolution * spread, hy = 0.5 * g.cols * g.resolution * spread;
  if (r.chance(0.25)) {  // on a pixel centre
    const int row = r.integer(-2, g.rows + 1), col = r.integer(-2, g.cols + 1);
    return g.pixel_center(row, col);
  }
  if (r.chance(0.15)) {  // on a pixel corner
    const int row = r.integer(-2, g.rows + 1), col = r.integer(-2, g.cols + 1);
    const kernels::Vec2 c = g.pixel_center(row, col);
    return {c.x + 0.5 * g.resolution, c.y + 0.5 * g.resolution};
  }
  return {g.center_x + r.uniform(-hx, hx), g.center_y + r.uniform(-hy, hy)};
}

inline kernels::RasterScene random_scene(Random& r, const kernels::GridSpec& g, int channels, int max_prims) {
  kernels::RasterScene s;
  const int n = r.integer(0, max_prims);
  for (int i = 0; i < n; ++i) {
    const int kind = r.integer(0, 5);
    const int ch = r.integer(0, channels - 1);
    const float value = r.chance(0.5) ? 1.0f : static_cast<float>(r.uniform(0.05, 2.0));
    if (kind <= 1) {  // arbitrary polygon (often self-intersecting)
      kernels::RasterPolygon p{{}, ch, value};
      const int k = r.integer(0, 9);
      for (int j = 0; j < k; ++j) p.points.push_back(random_point(r, g));
      s.polygons.push_back(p);
    } else if (kind == 2) {  // star-shaped concave polygon
      kernels::RasterPolygon p{{}, ch, value};
      const kernels::Vec2 c = random_point(r, g, 1.0);
      const int k = r.integer(3, 40);
      const double rmax = r.uniform(0.5, 0.6 * std::max(g.rows, g.cols)) * g.resolution;
      for (int j = 0; j < k; ++j) {
        const double a = 2 * std::numbers::pi * j / k;
        const double rad = rmax * r.uniform(0.2, 1.0);
        p.points.push_back({c.x + rad * std::cos(a), c.y + rad * std::sin(a)});
      }
      if (r.chance(0.5)) std::reverse(p.points.begin(), p.points.end());
      s.polygons.push_back(p);
    } else if (kind == 3) {  // polyline
      kernels::RasterPolyline l{{}, r.uniform(0.0, 3.0) * g.resolution, ch, value};
      const int k = r.integer(0, 12);
      for (int j = 0; j < k; ++j) l.points.push_back(random_point(r, g));
      if (k >= 2 && r.chance(0.2)) l.points[1] = l.points[0];  // a zero-length segment
      s.polylines.push_back(l);
    } else if (kind == 4) {  // box
      const double m = std::max(g.rows, g.cols) * g.resolution;
      s.boxes.push_back({random_point(r, g), r.uniform(-4, 4), r.uniform(0, 0.5 * m), r.uniform(0, 0.3 * m), ch, value});
    } else {  // degenerate: collinear or repeated points
      kernels::RasterPolygon p{{}, ch, value};
      const kernels::Vec2 a = random_point(r, g), b = random_point(r, g);
      for (int j = 0; j < 4; ++j) {
        const double t = r.uniform(-1, 2);
        p.points.push_back(r.chance(0.5) ? a : kernels::Vec2{a.x + t * (b.x - a.x), a.y + t * (b.y - a.y)});
      }
      s.polygons.push_back(p);
    }
  }
  return s;
}

}  // namespace hoplan::testing
