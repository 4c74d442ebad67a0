// The raster kernel's setup (both devices): validate the scene, transform it to pixels,
// clip, offset polylines and boxes into polygons, snap the edges to the fixed-point grid.
#include "kernels/raster.h"
#include "kernels/detail/scratch_impl.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>

namespace hoplan::kernels {
namespace {

struct PixelPoint {
  double u, v;
};
using Contour = std::vector<PixelPoint>;

std::string describe(const char* kind, std::size_t index) {
  return std::string(kind) + " " + std::to_string(index);
}

[[noreturn]] void fail(const std::string& what) { throw RasterInputError("rasterize: " + what); }

void check_primitive(const char* kind, std::size_t index, int channel, int channels, float value) {
  if (channel < 0 || channel >= channels) {
    fail(describe(kind, index) + ": channel " + std::to_string(channel) + " is outside [0, " +
         std::to_string(channels) + ")");
  }
  if (!std::isfinite(value)) fail(describe(kind, index) + ": value is NaN or infinite");
}

void check_length(const char* kind, std::size_t index, const char* field, double v) {
  if (!std::isfinite(v) || v < 0.0) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%g", v);
    fail(describe(kind, index) + ": " + field + " must be finite and >= 0, got " + buf);
  }
}

[[noreturn]] void fail_point(const char* kind, std::size_t index, std::size_t point, Vec2 p, bool finite) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "(x=%g, y=%g)", p.x, p.y);
  if (!finite) {
    fail(describe(kind, index) + ", point " + std::to_string(point) + ": coordinate is NaN or infinite " + buf);
  }
  fail(describe(kind, index) + ", point " + std::to_string(point) + " " + buf + " is more than 1e12 pixels from the grid");
}

inline PixelPoint to_pixel_checked(const GridSpec& grid, double inv_res, Vec2 p, const char* kind, std::size_t index,
                                   std::size_t point) {
  const Vec2 uv = grid.to_pixel(p, inv_res);
  // One test catches NaN, infinities and out-of-range values (NaN fails every <=).
  if (!(std::abs(uv.x) <= kMaxPixelCoordinate && std::abs(uv.y) <= kMaxPixelCoordinate)) {
    fail_point(kind, index, point, p, std::isfinite(p.x) && std::isfinite(p.y));
  }
  return {uv.x, uv.y};
}

double signed_area2(const Contour& c) {
  double a = 0.0;
  for (std::size_t i = 0, n = c.size(); i < n; ++i) {
    const PixelPoint& p = c[i];
    const PixelPoint& q = c[(i + 1) % n];
    a += p.u * q.v - q.u * p.v;
  }
  return a;
}

// Sutherland-Hodgman against one axis-aligned half-plane. Keeps points with
// coord(p) >= bound (keep_greater) or <= bound. New vertices lie exactly on the bound.
void clip_half_plane(const Contour& in, Contour& out, bool axis_u, double bound, bool keep_greater) {
  out.clear();
  const std::size_t n = in.size();
  auto coord = [axis_u](const PixelPoint& p) { return axis_u ? p.u : p.v; };
  auto inside = [&](const PixelPoint& p) {
    return keep_greater ? coord(p) >= bound : coord(p) <= bound;
  };
  auto intersect = [&](const PixelPoint& a, const PixelPoint& b) {
    const double t = (bound - coord(a)) / (coord(b) - coord(a));
    return axis_u ? PixelPoint{bound, a.v + t * (b.v - a.v)} : PixelPoint{a.u + t * (b.u - a.u), bound};
  };
  for (std::size_t i = 0; i < n; ++i) {
    const PixelPoint& cur = in[i];
    const PixelPoint& prev = in[(i + n - 1) % n];
    const bool cur_in = inside(cur);
    const bool prev_in = inside(prev);
    if (cur_in) {
      if (!prev_in) out.push_back(intersect(prev, cur));
      out.push_back(cur);
    } else if (prev_in) {
      out.push_back(intersect(prev, cur));
    }
  }
}

std::int64_t floor_div(std::int64_t a, std::int64_t b) {  // b > 0
  std::int64_t q = a / b;
  if ((a % b) != 0 && (a < 0)) --q;
  return q;
}

// The builder's clip and snap buffers.
struct BuilderScratch {
  Contour a, b;
  std::vector<std::array<std::int32_t, 2>> snapped;
};

// Builds primitives and edges, in the caller's scratch so repeated calls reuse it.
class Builder {
 public:
  Builder(const GridSpec& grid, PreparedRaster& out, BuilderScratch& scratch)
      : grid_(grid), out_(out), a_(scratch.a), b_(scratch.b), snapped_(scratch.snapped) {}

  void begin(int channel, float value) {
    current_ = RasterPrimitive{channel, static_cast<std::int32_t>(out_.edges.size()), 0, value,
                               INT32_MAX, INT32_MAX, INT32_MIN, INT32_MIN};
  }

  // Clip to the guard band, snap to fixed point, append the non-horizontal edges.
  void add_contour(const Contour& contour) {
    if (contour.size() < 3) return;
    const double g = kGuardBandPx;
    const double lo_u = -g, hi_u = grid_.cols + g, lo_v = -g, hi_v = grid_.rows + g;
    double min_u = contour[0].u, max_u = min_u, min_v = contour[0].v, max_v = min_v;
    for (const PixelPoint& p : contour) {
      min_u = std::min(min_u, p.u);
      max_u = std::max(max_u, p.u);
      min_v = std::min(min_v, p.v);
      max_v = std::max(max_v, p.v);
    }
    if (max_u < lo_u || min_u > hi_u || max_v < lo_v || min_v > hi_v) return;  // wholly outside
    const Contour* src = &contour;
    if (min_u < lo_u || max_u > hi_u || min_v < lo_v || max_v > hi_v) {  // clip only when needed
      clip_half_plane(contour, a_, true, lo_u, true);
      clip_half_plane(a_, b_, true, hi_u, false);
      clip_half_plane(b_, a_, false, lo_v, true);
      clip_half_plane(a_, b_, false, hi_v, false);
      if (b_.size() < 3) return;
      src = &b_;
    }
    snapped_.clear();
    for (const PixelPoint& p : *src) snapped_.push_back({snap(p.u), snap(p.v)});
    const std::size_t n = snapped_.size();
    for (std::size_t i = 0; i < n; ++i) {
      const auto& p = snapped_[i];
      const auto& q = snapped_[i + 1 == n ? 0 : i + 1];
      current_.col0 = std::min(current_.col0, p[0]);
      current_.col1 = std::max(current_.col1, p[0]);
      current_.row0 = std::min(current_.row0, p[1]);
      current_.row1 = std::max(current_.row1, p[1]);
      if (p[1] == q[1]) continue;  // horizontal: never changes a winding number
      out_.edges.push_back({p[0], p[1], q[0], q[1]});
      ++current_.edge_count;
    }
  }

  // Round half away from zero to the fixed-point grid (|x| is bounded by the clip).
  static std::int32_t snap(double x) {
    const double t = x * kSubpixelOne;
    std::int64_t i = static_cast<std::int64_t>(t);  // exact: |t| < 2^31
    const double frac = t - static_cast<double>(i);
    if (frac >= 0.5) ++i;
    if (frac <= -0.5) --i;
    return static_cast<std::int32_t>(i);
  }

  // Turns the fixed-point extent into clamped pixel bounds; drops empty primitives.
  void end() {
    if (current_.edge_count == 0) {
      out_.edges.resize(static_cast<std::size_t>(current_.first_edge));
      return;
    }
    RasterPrimitive p = current_;
    p.col0 = static_cast<std::int32_t>(std::max<std::int64_t>(0, floor_div(p.col0, kSubpixelOne)));
    p.row0 = static_cast<std::int32_t>(std::max<std::int64_t>(0, floor_div(p.row0, kSubpixelOne)));
    p.col1 = static_cast<std::int32_t>(std::min<std::int64_t>(grid_.cols - 1, floor_div(p.col1, kSubpixelOne)));
    p.row1 = static_cast<std::int32_t>(std::min<std::int64_t>(grid_.rows - 1, floor_div(p.row1, kSubpixelOne)));
    if (p.col0 > p.col1 || p.row0 > p.row1) {
      out_.edges.resize(static_cast<std::size_t>(p.first_edge));
      return;
    }
    out_.primitives.push_back(p);
  }

 private:
  const GridSpec& grid_;
  PreparedRaster& out_;
  RasterPrimitive current_{};
  Contour& a_;
  Contour& b_;
  std::vector<std::array<std::int32_t, 2>>& snapped_;
};

// One rectangle per segment, all of one orientation so their nonzero union is exact.
// At interior joins each segment is extended by half the width along itself: the
// overlap of the two extended rectangles covers the outer corner at any angle (it
// contains the bevel triangle), with no extra primitives; the two ends stay butt.
void add_polyline_pieces(const Contour& pts, double half_width, Builder& builder, Contour& piece) {
  if (!(half_width > 0.0)) return;
  // Indices of the points that start a non-degenerate segment.
  std::size_t first = pts.size(), last = 0;
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    if (pts[i + 1].u != pts[i].u || pts[i + 1].v != pts[i].v) {
      first = std::min(first, i);
      last = i;
    }
  }
  for (std::size_t i = first; i + 1 < pts.size() && i <= last; ++i) {
    const double du = pts[i + 1].u - pts[i].u;
    const double dv = pts[i + 1].v - pts[i].v;
    const double len = std::sqrt(du * du + dv * dv);
    if (!(len > 0.0)) continue;
    const double tu = du / len * half_width, tv = dv / len * half_width;  // along, scaled
    const double nu = -tv, nv = tu;                                        // normal, scaled
    const double back = i == first ? 0.0 : 1.0, ahead = i == last ? 0.0 : 1.0;
    const PixelPoint a{pts[i].u - back * tu, pts[i].v - back * tv};
    const PixelPoint b{pts[i + 1].u + ahead * tu, pts[i + 1].v + ahead * tv};
    piece.assign({{a.u + nu, a.v + nv}, {b.u + nu, b.v + nv}, {b.u - nu, b.v - nv}, {a.u - nu, a.v - nv}});
    if (signed_area2(piece) < 0.0) std::reverse(piece.begin(), piece.end());  // one orientation: union
    builder.add_contour(piece);
  }
}

}  // namespace

struct RasterPrepareBuffers {
  BuilderScratch builder;
  Contour contour;
  Contour piece;
};
template class KernelScratch<RasterPrepareBuffers>;

void prepare_raster(const RasterScene& scene, const GridSpec& grid, int channels, Coverage coverage,
                    PreparedRaster& out, RasterPrepareScratch* scratch_in) {
  if (grid.rows < 1 || grid.cols < 1 || grid.rows > kMaxGridSide || grid.cols > kMaxGridSide) {
    fail("grid must be between 1 and " + std::to_string(kMaxGridSide) + " pixels a side, got " +
         std::to_string(grid.rows) + " x " + std::to_string(grid.cols));
  }
  if (!(grid.resolution > 0.0) || !std::isfinite(grid.resolution) || !std::isfinite(grid.center_x) ||
      !std::isfinite(grid.center_y)) {
    fail("grid resolution must be > 0 and its centre finite");
  }
  if (channels < 1) fail("channels must be >= 1");
  const int s = static_cast<int>(coverage);
  if (s != 1 && s != 2 && s != 4) fail("coverage must be hard, 2x2 or 4x4 samples");

  out.grid = grid;
  out.channels = channels;
  out.samples_per_axis = s;
  out.edges.clear();
  out.primitives.clear();

  std::optional<RasterPrepareScratch> local;
  auto& [scratch, contour, piece] = buffers_of(scratch_in, local);
  Builder builder(grid, out, scratch);
  const double inv_res = 1.0 / grid.resolution;
  for (std::size_t i = 0; i < scene.polygons.size(); ++i) {
    const RasterPolygon& poly = scene.polygons[i];
    check_primitive("polygon", i, poly.channel, channels, poly.value);
    contour.clear();
    for (std::size_t k = 0; k < poly.points.size(); ++k) {
      contour.push_back(to_pixel_checked(grid, inv_res, poly.points[k], "polygon", i, k));
    }
    builder.begin(poly.channel, poly.value);
    builder.add_contour(contour);
    builder.end();
  }
  for (std::size_t i = 0; i < scene.polylines.size(); ++i) {
    const RasterPolyline& line = scene.polylines[i];
    check_primitive("polyline", i, line.channel, channels, line.value);
    check_length("polyline", i, "width", line.width);
    contour.clear();
    for (std::size_t k = 0; k < line.points.size(); ++k) {
      contour.push_back(to_pixel_checked(grid, inv_res, line.points[k], "polyline", i, k));
    }
    builder.begin(line.channel, line.value);
    add_polyline_pieces(contour, 0.5 * line.width / grid.resolution, builder, piece);
    builder.end();
  }
  for (std::size_t i = 0; i < scene.boxes.size(); ++i) {
    const RasterBox& box = scene.boxes[i];
    check_primitive("box", i, box.channel, channels, box.value);
    check_length("box", i, "length", box.length);
    check_length("box", i, "width", box.width);
    if (!std::isfinite(box.heading)) fail(describe("box", i) + ": heading is NaN or infinite");
    const double c = std::cos(box.heading), sn = std::sin(box.heading);
    const double hl = 0.5 * box.length, hw = 0.5 * box.width;
    contour.clear();
    const double corners[4][2] = {{hl, hw}, {-hl, hw}, {-hl, -hw}, {hl, -hw}};
    for (int k = 0; k < 4; ++k) {
      const Vec2 p{box.center.x + c * corners[k][0] - sn * corners[k][1],
                   box.center.y + sn * corners[k][0] + c * corners[k][1]};
      contour.push_back(to_pixel_checked(grid, inv_res, p, "box", i, static_cast<std::size_t>(k)));
    }
    builder.begin(box.channel, box.value);
    builder.add_contour(contour);
    builder.end();
  }

  const auto by_channel = [](const RasterPrimitive& a, const RasterPrimitive& b) { return a.channel < b.channel; };
  // stable_sort takes a temporary buffer even for sorted input (the footprints' boxes come
  // one per channel, in order).
  if (!std::is_sorted(out.primitives.begin(), out.primitives.end(), by_channel))
    std::stable_sort(out.primitives.begin(), out.primitives.end(), by_channel);
  out.channel_begin.assign(static_cast<std::size_t>(channels) + 1, 0);
  for (const RasterPrimitive& p : out.primitives) ++out.channel_begin[static_cast<std::size_t>(p.channel) + 1];
  for (int c = 0; c < channels; ++c) out.channel_begin[c + 1] += out.channel_begin[c];
}

PreparedRaster prepare_raster(const RasterScene& scene, const GridSpec& grid, int channels, Coverage coverage) {
  PreparedRaster out;
  prepare_raster(scene, grid, channels, coverage, out);
  return out;
}

}  // namespace hoplan::kernels
