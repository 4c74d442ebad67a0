#include "kernels/select_points.h"

#include "kernels/parallel.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <string>

namespace hoplan::kernels {
namespace {

void check_args(ConstTensorViewF map, const GridSpec& grid, int count) {
  if (map.n() != 1 || map.h() != grid.rows || map.w() != grid.cols) {
    throw SelectInputError("select_points: map must be [1, T, " + std::to_string(grid.rows) + ", " +
                           std::to_string(grid.cols) + "] for its grid");
  }
  if (count < 0 || count > kSelectMaxCount) {
    throw SelectInputError("select_points: count must be in [0, " + std::to_string(kSelectMaxCount) + "], got " +
                           std::to_string(count));
  }
}

// Keeps the `count` smallest keys of step t in a bounded max-heap (one comparison for
// most pixels) and writes them in key order. Keys are unique, so the set is the same
// whatever the algorithm, and so is the GPU's.
template <typename KeyOf>
void select_step(ConstTensorViewF map, const GridSpec& grid, int t, int count, KeyOf key_of, PointSelection& out,
                 std::vector<std::uint64_t>& heap) {
  heap.clear();
  if (count == 0) return;
  for (int row = 0; row < grid.rows; ++row) {
    const float* v = map.row(0, t, row);
    for (int col = 0; col < grid.cols; ++col) {
      const auto k = key_of(v[col], row, col);
      if (!k) continue;
      if (heap.size() < static_cast<std::size_t>(count)) {
        heap.push_back(*k);
        std::push_heap(heap.begin(), heap.end());
      } else if (*k < heap.front()) {
        std::pop_heap(heap.begin(), heap.end());
        heap.back() = *k;
        std::push_heap(heap.begin(), heap.end());
      }
    }
  }
  std::sort_heap(heap.begin(), heap.end());
  out.counts[t] = static_cast<int>(heap.size());
  for (std::size_t i = 0; i < heap.size(); ++i) {
    const int pixel = static_cast<int>(heap[i] & 0xffffffffu);
    const int row = pixel / grid.cols, col = pixel % grid.cols;
    out.points[static_cast<std::size_t>(t) * count + i] = {grid.pixel_center(row, col), map.at(0, t, row, col), pixel};
  }
}

void reset(PointSelection& out, int steps, int count) {
  out.steps = steps;
  out.per_step = count;
  out.counts.assign(static_cast<std::size_t>(steps), 0);
  out.points.assign(static_cast<std::size_t>(steps) * count, SelectedPoint{});
}

}  // namespace

std::array<std::int32_t, 2> quantize_anchor(const GridSpec& grid, Vec2 anchor) {
  if (!std::isfinite(anchor.x) || !std::isfinite(anchor.y)) throw SelectInputError("select_points: anchor is NaN or infinite");
  const Vec2 uv = grid.to_pixel(anchor);
  auto q = [](double px, int side) {
    const double c = std::clamp(px, -static_cast<double>(kAnchorClampPx), static_cast<double>(side + kAnchorClampPx));
    return static_cast<std::int32_t>(std::lround(c * kAnchorUnitsPerPixel));
  };
  return {q(uv.x, grid.cols), q(uv.y, grid.rows)};
}

void check_finite_map(ConstTensorViewF map, const char* what) {
  for (int t = 0; t < map.c(); ++t) {
    for (int y = 0; y < map.h(); ++y) {
      const float* v = map.row(0, t, y);
      for (int x = 0; x < map.w(); ++x) {
        if (std::isnan(v[x])) {
          throw SelectInputError(std::string(what) + ": NaN at step " + std::to_string(t) + ", row " +
                                 std::to_string(y) + ", col " + std::to_string(x));
        }
      }
    }
  }
}

void select_nearest_cpu(ConstTensorViewF map, const GridSpec& grid, std::span<const Vec2> anchors, float threshold,
                        int count, PointSelection& out, int threads) {
  check_args(map, grid, count);
  if (static_cast<int>(anchors.size()) != map.c()) {
    throw SelectInputError("select_points: " + std::to_string(anchors.size()) + " anchors for " +
                           std::to_string(map.c()) + " steps");
  }
  if (std::isnan(threshold)) throw SelectInputError("select_points: threshold is NaN");
  check_finite_map(map, "collision map");
  reset(out, map.c(), count);
  std::vector<std::array<std::int32_t, 2>> quantized;
  for (const Vec2& a : anchors) quantized.push_back(quantize_anchor(grid, a));
  parallel_for(map.c(), threads, [&](int t) {
    std::vector<std::uint64_t> keys;
    const auto anchor = quantized[static_cast<std::size_t>(t)];
    select_step(map, grid, t, count, [&](float v, int row, int col) -> std::optional<std::uint64_t> {
      if (!(v >= threshold)) return std::nullopt;
      return nearest_key(anchor, row, col, grid.cols);
    }, out, keys);
  });
}

void select_top_cpu(ConstTensorViewF map, const GridSpec& grid, int count, PointSelection& out, int threads) {
  check_args(map, grid, count);
  check_finite_map(map, "heatmap");
  reset(out, map.c(), count);
  parallel_for(map.c(), threads, [&](int t) {
    std::vector<std::uint64_t> keys;
    select_step(map, grid, t, count, [&](float v, int row, int col) -> std::optional<std::uint64_t> {
      return top_key(v, static_cast<std::uint32_t>(row * grid.cols + col));
    }, out, keys);
  });
}

}  // namespace hoplan::kernels
