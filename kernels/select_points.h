#pragma once
// Step 4 of the collision map: the points the post-solver sees.
//   nearest: per timestep t, the `count` pixels of map[t] with value >= threshold that
//            are nearest to anchor[t] (the network's tau_t), for the collision cost;
//   top:     per timestep t, the `count` highest pixels of map[t], for the heatmap cost.
// Ordering uses exact integer keys, so CPU and GPU return identical sets in the same
// order: nearest sorts by (squared distance in 1/4-pixel units, pixel index), top by
// (value descending, pixel index). Anchors are quantised to 1/4 pixel in setup (and
// clamped to within 4096 pixels of the grid) so distances are integers on both devices.
#include <array>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <vector>

#include "kernels/grid.h"
#include "kernels/tensor_view.h"

namespace hoplan::kernels {

inline constexpr int kSelectMaxCount = 256;  // per timestep (the GPU sorts them in shared memory)
inline constexpr int kAnchorUnitsPerPixel = 4;
inline constexpr int kAnchorClampPx = 4096;

struct SelectedPoint {
  Vec2 position;       // pixel centre, metres (grid frame)
  float weight = 0.f;  // the map's value there
  int pixel = -1;      // flat index row * cols + col
};

struct PointSelection {
  int steps = 0;
  int per_step = 0;                   // the requested count
  std::vector<int> counts;            // [steps]: how many were found (<= per_step)
  std::vector<SelectedPoint> points;  // [steps * per_step], the first counts[t] valid, in key order
  std::span<const SelectedPoint> step(int t) const {
    return {points.data() + static_cast<std::size_t>(t) * per_step, static_cast<std::size_t>(counts[t])};
  }
};

// Anchor of step t in 1/4-pixel units (u, v), as both devices use it.
std::array<std::int32_t, 2> quantize_anchor(const GridSpec& grid, Vec2 anchor);

// Sort key of a pixel for "top": value descending, then index (NaN rejected before).
inline std::uint64_t top_key(float value, std::uint32_t index) {
  std::uint32_t bits;
  static_assert(sizeof bits == sizeof value);
  __builtin_memcpy(&bits, &value, sizeof bits);
  const std::uint32_t ordered = (bits & 0x80000000u) ? ~bits : (bits | 0x80000000u);  // ascending in value
  return (static_cast<std::uint64_t>(~ordered) << 32) | index;
}

inline std::uint64_t nearest_key(std::array<std::int32_t, 2> anchor, int row, int col, int cols) {
  const std::int64_t du = static_cast<std::int64_t>(col) * kAnchorUnitsPerPixel + kAnchorUnitsPerPixel / 2 - anchor[0];
  const std::int64_t dv = static_cast<std::int64_t>(row) * kAnchorUnitsPerPixel + kAnchorUnitsPerPixel / 2 - anchor[1];
  return (static_cast<std::uint64_t>(du * du + dv * dv) << 32) | static_cast<std::uint32_t>(row * cols + col);
}

// The CPU kernels' working buffers, owned by the caller and reused between calls: once
// grown, a call allocates nothing. Per timestep, as the kernels parallelise over steps.
struct SelectScratch {
  std::vector<std::array<std::int32_t, 2>> anchors;  // quantised (nearest only)
  std::vector<std::vector<std::uint64_t>> keys;      // [steps]: each step's candidate keys
  std::vector<std::vector<float>> row_max;           // [steps]: row maxima (top only)
};

class SelectInputError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

// map [1, T, H, W] on `grid`; anchors: T points in the grid's frame (metres).
// `threads` over timesteps (0 = all cores); the result does not depend on it. Without
// `scratch`, the buffers are allocated for this call.
void select_nearest_cpu(ConstTensorViewF map, const GridSpec& grid, std::span<const Vec2> anchors, float threshold,
                        int count, PointSelection& out, int threads = 0, SelectScratch* scratch = nullptr);
void select_top_cpu(ConstTensorViewF map, const GridSpec& grid, int count, PointSelection& out, int threads = 0,
                    SelectScratch* scratch = nullptr);

// Throws SelectInputError naming the first NaN (step, row, col); shared by both devices.
void check_finite_map(ConstTensorViewF map, const char* what);

}  // namespace hoplan::kernels
