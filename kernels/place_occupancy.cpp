#include "kernels/place_occupancy.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace hoplan::kernels {
namespace {

std::string dims(const std::array<int, 4>& s) {
  return "[" + std::to_string(s[0]) + ", " + std::to_string(s[1]) + ", " + std::to_string(s[2]) + ", " + std::to_string(s[3]) + "]";
}

}  // namespace

GridOffset grid_offset(const GridSpec& from, const GridSpec& to) {
  if (std::abs(from.resolution - to.resolution) > 1e-12) throw std::invalid_argument("place_occupancy: the grids' resolutions differ");
  const double dr = (to.top_x() - from.top_x()) / to.resolution, dc = (to.left_y() - from.left_y()) / to.resolution;
  const GridOffset o{static_cast<int>(std::lround(dr)), static_cast<int>(std::lround(dc))};
  if (std::abs(dr - o.rows) > 1e-9 || std::abs(dc - o.cols) > 1e-9)
    throw std::invalid_argument("place_occupancy: the grids are not a whole number of pixels apart");
  return o;
}

void check_place_occupancy(const std::array<int, 4>& occupancy, const std::array<int, 4>& out, const std::array<int, 4>* tracked, float cut) {
  if (occupancy[0] != 1 || out[0] != 1 || out[1] != occupancy[1] || (tracked && *tracked != out))
    throw std::invalid_argument("place_occupancy: expected occupancy [1, T, Hs, Ws], out [1, T, H, W] and tracked like out; got occupancy " +
                                dims(occupancy) + ", out " + dims(out) + (tracked ? ", tracked " + dims(*tracked) : ""));
  if (!(cut >= 0.0f)) throw std::invalid_argument("place_occupancy: cut " + std::to_string(cut) + " is negative");
}

void place_occupancy_cpu(ConstTensorViewF occupancy, GridOffset offset, float cut, const ConstTensorViewF* tracked, TensorViewF out) {
  check_place_occupancy(occupancy.shape, out.shape, tracked ? &tracked->shape : nullptr, cut);
  const int steps = occupancy.c(), rows = out.h(), cols = out.w();
  // The destination rows and columns that a source pixel covers.
  const int r0 = std::clamp(offset.rows, 0, rows), r1 = std::clamp(occupancy.h() + offset.rows, r0, rows);
  const int c0 = std::clamp(offset.cols, 0, cols), c1 = std::clamp(occupancy.w() + offset.cols, c0, cols);
  for (int t = 0; t < steps; ++t)
    for (int r = 0; r < rows; ++r) {
      float* o = out.row(0, t, r);
      std::fill(o, o + cols, 0.0f);
      if (r >= r0 && r < r1 && c1 > c0) {
        const float* from = occupancy.row(0, t, r - offset.rows) + (c0 - offset.cols);
        std::copy(from, from + (c1 - c0), o + c0);
      }
      if (cut > 0.0f)
        for (int c = 0; c < cols; ++c) o[c] = o[c] >= cut ? 1.0f : 0.0f;
      if (tracked) {
        const float* b = tracked->row(0, t, r);
        for (int c = 0; c < cols; ++c) o[c] = std::max(o[c], b[c]);
      }
    }
}

}  // namespace hoplan::kernels
