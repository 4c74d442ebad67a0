#pragma once
// The agent term of eq. 1 on the collision grid: the network's predicted occupancy, made on
// the raster grid, placed where it lies on the collision grid, optionally cut to 0 / 1, and
// max-combined with the tracked agents' boxes drawn there at constant velocity:
//   agent[t, r, c] = max(cut(occupancy[t, r - row_offset, c - col_offset]), tracked[t, r, c])
// where a source pixel off the occupancy grid reads 0 and cut(v) = v >= cut ? 1 : 0 when
// cut > 0 (v itself otherwise). The grids share a resolution and lie whole pixels apart, so
// nothing is resampled: the kernel is exact, and the GLSL one (place_occupancy.comp) gives
// the same bits.
#include "kernels/grid.h"
#include "kernels/tensor_view.h"

namespace hoplan::kernels {

// Source row r lands at destination row r + rows, column c at c + cols.
struct GridOffset {
  int rows = 0, cols = 0;
};

// The offset from grid `from` to grid `to`. Throws std::invalid_argument when their
// resolutions differ or they are not a whole number of pixels apart.
GridOffset grid_offset(const GridSpec& from, const GridSpec& to);

// The shape and cut rules of place_occupancy_cpu (tracked may be nullptr): throws
// std::invalid_argument naming what is wrong. The GL op checks its device inputs by it too.
void check_place_occupancy(const std::array<int, 4>& occupancy, const std::array<int, 4>& out, const std::array<int, 4>* tracked, float cut);

// occupancy [1, T, Hs, Ws]; tracked nullptr or [1, T, H, W]; out [1, T, H, W] (every pixel
// written). Throws std::invalid_argument on mismatched shapes or a negative cut.
void place_occupancy_cpu(ConstTensorViewF occupancy, GridOffset offset, float cut, const ConstTensorViewF* tracked, TensorViewF out);

}  // namespace hoplan::kernels
