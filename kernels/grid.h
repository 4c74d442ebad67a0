#pragma once
// The raster grid and its pixel <-> metre transform: the one place this fact lives.
//
// A grid of `rows` x `cols` pixels of `resolution` metres, centred on (center_x,
// center_y) in the frame its primitives are given in (the ego frame, usually, where
// the centre is the rear axle at the origin). Forward (+x) is up and left (+y) is left:
// pixel (row r, col c) has its centre at
//     x = center_x + rows/2 * res - (r + 0.5) * res
//     y = center_y + cols/2 * res - (c + 0.5) * res
// which for the default 224 x 224 at 0.5 m/px is x = 56 - (r + 0.5) res (docs/conventions.md).
//
// "Pixel space" (u, v) is continuous with u along columns and v along rows, so pixel
// (r, c) spans u in [c, c + 1), v in [r, r + 1) and its centre is (c + 0.5, r + 0.5).
// Half-open in pixel space means the default grid covers x, y in (-56, 56] in metres.
#include <cmath>

namespace hoplan::kernels {

struct Vec2 {
  double x = 0.0;
  double y = 0.0;
};

struct GridSpec {
  int rows = 224;
  int cols = 224;
  double resolution = 0.5;  // metres per pixel
  double center_x = 0.0;    // metres, frame of the primitives
  double center_y = 0.0;

  // Top edge (largest x) and left edge (largest y) of the grid, in metres.
  double top_x() const { return center_x + 0.5 * rows * resolution; }
  double left_y() const { return center_y + 0.5 * cols * resolution; }

  // Metres -> continuous pixel space (u = column axis, v = row axis).
  Vec2 to_pixel(Vec2 p) const { return to_pixel(p, 1.0 / resolution); }
  // The same with 1 / resolution precomputed (hot loops); bit-identical to to_pixel.
  Vec2 to_pixel(Vec2 p, double inv_resolution) const {
    return {(left_y() - p.y) * inv_resolution, (top_x() - p.x) * inv_resolution};
  }

  // Centre of pixel (row, col) in metres.
  Vec2 pixel_center(int row, int col) const {
    return {top_x() - (row + 0.5) * resolution, left_y() - (col + 0.5) * resolution};
  }

  // Pixel containing the metre point, or false if outside the grid.
  bool pixel_of(Vec2 p, int& row, int& col) const {
    const Vec2 uv = to_pixel(p);
    if (!(uv.x >= 0.0 && uv.y >= 0.0 && uv.x < cols && uv.y < rows)) return false;
    col = static_cast<int>(std::floor(uv.x));
    row = static_cast<int>(std::floor(uv.y));
    return true;
  }
};

// The defaults of docs/conventions.md: the 6-channel input raster and the heatmap grid.
inline constexpr GridSpec kRasterGrid{224, 224, 0.5, 0.0, 0.0};
inline constexpr GridSpec kHeatmapGrid{448, 448, 0.25, 0.0, 0.0};

}  // namespace hoplan::kernels
