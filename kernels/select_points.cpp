#include "kernels/select_points.h"

#include "kernels/detail/parallel.h"

#include <algorithm>
#include <functional>
#include <cmath>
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

// Whether a row holds a NaN, without a branch per pixel (the comparison vectorises).
bool row_has_nan(const float* v, int n) {
  int bad = 0;
  for (int x = 0; x < n; ++x) bad |= v[x] != v[x];
  return bad != 0;
}

// The largest value of a row with no NaN (-inf when empty). `x > m ? x : m` is exactly
// SSE's maxps, which the compiler then uses; 8 lanes keep the reduction in registers.
float row_max(const float* v, int n) {
  constexpr int kLanes = 8;
  float m[kLanes];
  for (float& l : m) l = -INFINITY;
  int x = 0;
  for (; x + kLanes <= n; x += kLanes)
    for (int j = 0; j < kLanes; ++j) m[j] = v[x + j] > m[j] ? v[x + j] : m[j];
  float best = -INFINITY;
  for (float l : m) best = l > best ? l : best;
  for (; x < n; ++x) best = v[x] > best ? v[x] : best;
  return best;
}

// Offers a key to the bounded max-heap of the `count` smallest keys seen so far.
inline void offer(std::vector<std::uint64_t>& heap, std::size_t count, std::uint64_t key) {
  if (heap.size() < count) {
    heap.push_back(key);
    std::push_heap(heap.begin(), heap.end());
  } else if (key < heap.front()) {
    std::pop_heap(heap.begin(), heap.end());
    heap.back() = key;
    std::push_heap(heap.begin(), heap.end());
  }
}

// Sorts the kept keys and writes step t's points in key order.
void write_step(ConstTensorViewF map, const GridSpec& grid, int t, int count, std::vector<std::uint64_t>& heap,
                PointSelection& out) {
  std::sort_heap(heap.begin(), heap.end());
  out.counts[t] = static_cast<int>(heap.size());
  for (std::size_t i = 0; i < heap.size(); ++i) {
    const int pixel = static_cast<int>(heap[i] & 0xffffffffu);
    const int row = pixel / grid.cols, col = pixel % grid.cols;
    out.points[static_cast<std::size_t>(t) * count + i] = {grid.pixel_center(row, col), map.at(0, t, row, col), pixel};
  }
}

// Each row's maximum of step t into maxima[0, rows), NaN for a row that holds a NaN.
void row_maxima(ConstTensorViewF map, const GridSpec& grid, int t, std::vector<float>& maxima) {
  maxima.resize(2 * static_cast<std::size_t>(grid.rows));  // the second half: select_top_step's copy
  for (int row = 0; row < grid.rows; ++row) {
    const float* v = map.row(0, t, row);
    maxima[static_cast<std::size_t>(row)] = row_has_nan(v, grid.cols) ? NAN : row_max(v, grid.cols);
  }
}

// Step t's `count` highest pixels, given its row maxima (no NaN). The count-th largest row
// maximum is a floor for them: that many rows each hold a pixel at least that high, so a
// pixel below it is not among the `count` highest. Only the rows that reach the floor are
// scanned, and only their pixels that reach it are offered to the bounded heap. Keys are
// unique, so the set and its order are those of offering every pixel, and the GPU's.
void select_top_step(ConstTensorViewF map, const GridSpec& grid, int t, int count, PointSelection& out,
                     std::vector<std::uint64_t>& heap, std::vector<float>& maxima) {
  heap.clear();
  if (count == 0) return;
  const auto rows = static_cast<std::size_t>(grid.rows);
  float floor = -INFINITY;
  if (static_cast<std::size_t>(count) <= rows) {
    const auto copy = maxima.begin() + static_cast<std::ptrdiff_t>(rows);
    std::copy(maxima.begin(), copy, copy);
    std::nth_element(copy, copy + (count - 1), maxima.end(), std::greater<float>());
    floor = copy[count - 1];
  }
  for (int row = 0; row < grid.rows; ++row) {
    if (maxima[static_cast<std::size_t>(row)] < floor) continue;
    const float* v = map.row(0, t, row);
    for (int col = 0; col < grid.cols; ++col)
      if (v[col] >= floor) offer(heap, static_cast<std::size_t>(count), top_key(v[col], static_cast<std::uint32_t>(row * grid.cols + col)));
  }
  write_step(map, grid, t, count, heap, out);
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
      if (!row_has_nan(v, map.w())) continue;  // one vectorised pass; the search only on a hit
      for (int x = 0; x < map.w(); ++x) {
        if (std::isnan(v[x])) {
          throw SelectInputError(std::string(what) + ": NaN at step " + std::to_string(t) + ", row " +
                                 std::to_string(y) + ", col " + std::to_string(x));
        }
      }
    }
  }
}

namespace {

// Exact "count nearest" by Chebyshev rings around the anchor's pixel: a pixel on ring
// rho is at least (rho - 1/2) px from the anchor along one axis, so once the heap is
// full and that bound for the next ring exceeds the worst kept distance, no pixel
// further out can enter (ties included: the bound is strict). Same set as a full scan.
void nearest_by_rings(ConstTensorViewF map, const GridSpec& grid, int t, std::array<std::int32_t, 2> anchor,
                      float threshold, int count, PointSelection& out, std::vector<std::uint64_t>& heap) {
  heap.clear();
  out.counts[t] = 0;
  if (count == 0) return;
  auto floor_div = [](std::int32_t a, std::int32_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); };
  const int ac = floor_div(anchor[0], kAnchorUnitsPerPixel), ar = floor_div(anchor[1], kAnchorUnitsPerPixel);
  auto visit = [&](int row, int col) {
    const float v = map.at(0, t, row, col);
    if (!(v >= threshold)) return;
    offer(heap, static_cast<std::size_t>(count), nearest_key(anchor, row, col, grid.cols));
  };
  // Rings that can touch the grid: from the anchor pixel's distance to it, to its far corner.
  const int dr0 = ar < 0 ? -ar : (ar >= grid.rows ? ar - grid.rows + 1 : 0);
  const int dc0 = ac < 0 ? -ac : (ac >= grid.cols ? ac - grid.cols + 1 : 0);
  const int first = std::max(dr0, dc0);
  const int last = std::max({std::abs(ar), std::abs(ar - (grid.rows - 1)), std::abs(ac), std::abs(ac - (grid.cols - 1))});
  for (int rho = first; rho <= last; ++rho) {
    const int r0 = std::max(0, ar - rho), r1 = std::min(grid.rows - 1, ar + rho);
    const int c0 = std::max(0, ac - rho), c1 = std::min(grid.cols - 1, ac + rho);
    if (rho == 0) {
      if (r0 <= r1 && c0 <= c1) visit(ar, ac);
    } else {
      for (int row : {ar - rho, ar + rho}) {
        if (row < 0 || row >= grid.rows) continue;
        for (int col = c0; col <= c1; ++col) visit(row, col);
      }
      for (int col : {ac - rho, ac + rho}) {
        if (col < 0 || col >= grid.cols) continue;
        for (int row = std::max(r0, ar - rho + 1); row <= std::min(r1, ar + rho - 1); ++row) visit(row, col);
      }
    }
    if (heap.size() == static_cast<std::size_t>(count)) {
      const std::int64_t bound = static_cast<std::int64_t>(kAnchorUnitsPerPixel) * (rho + 1) - kAnchorUnitsPerPixel / 2;
      if (bound > 0 && static_cast<std::uint64_t>(bound * bound) > (heap.front() >> 32)) break;
    }
  }
  write_step(map, grid, t, count, heap, out);
}

// The scratch's per-step key buffers, `steps` of them, each reserved at its bound (count)
// so that it never grows in a later call.
std::vector<std::vector<std::uint64_t>>& step_keys(SelectScratch& scratch, int steps, int count) {
  if (scratch.keys.size() < static_cast<std::size_t>(steps)) scratch.keys.resize(static_cast<std::size_t>(steps));
  for (auto& k : scratch.keys) k.reserve(static_cast<std::size_t>(count));
  return scratch.keys;
}

}  // namespace

void select_nearest_cpu(ConstTensorViewF map, const GridSpec& grid, std::span<const Vec2> anchors, float threshold,
                        int count, PointSelection& out, int threads, SelectScratch* scratch) {
  check_args(map, grid, count);
  if (static_cast<int>(anchors.size()) != map.c()) {
    throw SelectInputError("select_points: " + std::to_string(anchors.size()) + " anchors for " +
                           std::to_string(map.c()) + " steps");
  }
  if (std::isnan(threshold)) throw SelectInputError("select_points: threshold is NaN");
  check_finite_map(map, "collision map");
  reset(out, map.c(), count);
  SelectScratch local;
  SelectScratch& s = scratch ? *scratch : local;
  s.anchors.clear();
  for (const Vec2& a : anchors) s.anchors.push_back(quantize_anchor(grid, a));
  auto& keys = step_keys(s, map.c(), count);
  parallel_for(map.c(), threads, [&](int t) {
    const auto anchor = s.anchors[static_cast<std::size_t>(t)];
    nearest_by_rings(map, grid, t, anchor, threshold, count, out, keys[static_cast<std::size_t>(t)]);
  });
}

void select_top_cpu(ConstTensorViewF map, const GridSpec& grid, int count, PointSelection& out, int threads,
                    SelectScratch* scratch) {
  check_args(map, grid, count);
  SelectScratch local;
  SelectScratch& s = scratch ? *scratch : local;
  const auto steps = static_cast<std::size_t>(map.c());
  if (s.row_max.size() < steps) s.row_max.resize(steps);
  // The NaN check rides on the row maxima's pass; `out` is left as it was when it throws.
  parallel_for(map.c(), threads, [&](int t) { row_maxima(map, grid, t, s.row_max[static_cast<std::size_t>(t)]); });
  for (std::size_t t = 0; t < steps; ++t)
    for (int row = 0; row < grid.rows; ++row)
      if (std::isnan(s.row_max[t][static_cast<std::size_t>(row)])) check_finite_map(map, "heatmap");  // names the first
  reset(out, map.c(), count);
  auto& keys = step_keys(s, map.c(), count);
  parallel_for(map.c(), threads, [&](int t) {
    select_top_step(map, grid, t, count, out, keys[static_cast<std::size_t>(t)], s.row_max[static_cast<std::size_t>(t)]);
  });
}

}  // namespace hoplan::kernels
