#include "kernels/raster.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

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

// Builds primitives and edges; owns the scratch contours so repeated calls reuse them.
class Builder {
 public:
  Builder(const GridSpec& grid, PreparedRaster& out) : grid_(grid), out_(out) {}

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
  Contour a_, b_;
  std::vector<std::array<std::int32_t, 2>> snapped_;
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

void prepare_raster(const RasterScene& scene, const GridSpec& grid, int channels, Coverage coverage,
                    PreparedRaster& out) {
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

  Builder builder(grid, out);
  const double inv_res = 1.0 / grid.resolution;
  Contour contour;
  Contour piece;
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

  std::stable_sort(out.primitives.begin(), out.primitives.end(),
                   [](const RasterPrimitive& a, const RasterPrimitive& b) { return a.channel < b.channel; });
  out.channel_begin.assign(static_cast<std::size_t>(channels) + 1, 0);
  for (const RasterPrimitive& p : out.primitives) ++out.channel_begin[static_cast<std::size_t>(p.channel) + 1];
  for (int c = 0; c < channels; ++c) out.channel_begin[c + 1] += out.channel_begin[c];
}

PreparedRaster prepare_raster(const RasterScene& scene, const GridSpec& grid, int channels, Coverage coverage) {
  PreparedRaster out;
  prepare_raster(scene, grid, channels, coverage, out);
  return out;
}

int sample_winding(const PreparedRaster& prepared, const RasterPrimitive& p, std::int64_t su, std::int64_t sv) {
  int winding = 0;
  for (int k = 0; k < p.edge_count; ++k) {
    const RasterEdge& e = prepared.edges[static_cast<std::size_t>(p.first_edge + k)];
    const bool up = e.v0 < e.v1;
    const std::int64_t lo_u = up ? e.u0 : e.u1, lo_v = up ? e.v0 : e.v1;
    const std::int64_t hi_u = up ? e.u1 : e.u0, hi_v = up ? e.v1 : e.v0;
    if (lo_v <= sv && sv < hi_v && (su - lo_u) * (hi_v - lo_v) < (hi_u - lo_u) * (sv - lo_v)) {
      winding += up ? 1 : -1;
    }
  }
  return winding;
}

namespace {

void check_output(const PreparedRaster& prepared, const TensorViewF& out) {
  if (out.n() != 1 || out.c() != prepared.channels || out.h() != prepared.grid.rows ||
      out.w() != prepared.grid.cols) {
    fail("output tensor must be [1, " + std::to_string(prepared.channels) + ", " +
         std::to_string(prepared.grid.rows) + ", " + std::to_string(prepared.grid.cols) + "], got [" +
         std::to_string(out.n()) + ", " + std::to_string(out.c()) + ", " + std::to_string(out.h()) + ", " +
         std::to_string(out.w()) + "]");
  }
}

// Exact floor(m / d) and m mod d for d > 0 and |m| < 2^52, from an approximate
// quotient m * (1/d) in double (off by at most a few units) and an exact correction.
inline void floor_divmod(std::int64_t m, std::int64_t d, double inv_d, std::int64_t& q, std::int64_t& r) {
  q = static_cast<std::int64_t>(static_cast<double>(m) * inv_d);
  r = m - q * d;
  while (r < 0) {
    --q;
    r += d;
  }
  while (r >= d) {
    ++q;
    r -= d;
  }
}

// An edge being stepped down the sample rows. For sample row position sv, the samples
// strictly left of the edge's crossing are the sample columns J < k with
//   k = ceil(M / D),  M = lo_u*dv + du*(sv - lo_v) - off*dv,  D = step*dv,
// which is sample_winding's inequality solved for J. M grows by du*step per sample row,
// so k is stepped exactly as quotient + remainder, with no division per row.
struct ActiveEdge {
  std::int64_t q, r, d;  // M = q*D + r with 0 <= r < D (D = d)
  std::int64_t iq, ir;   // per-row increment of M, as quotient and remainder
  std::int32_t hi_v;
  int winding;

  std::int64_t k() const { return q + (r > 0 ? 1 : 0); }
  void step() {
    q += iq;
    r += ir;
    if (r >= d) {
      ++q;
      r -= d;
    }
  }
};

ActiveEdge start_edge(const RasterEdge& e, std::int64_t sv, std::int64_t step, std::int64_t off) {
  const bool up = e.v0 < e.v1;
  const std::int64_t lo_u = up ? e.u0 : e.u1, lo_v = up ? e.v0 : e.v1;
  const std::int64_t du = (up ? e.u1 : e.u0) - lo_u;
  ActiveEdge a;
  a.hi_v = up ? e.v1 : e.v0;
  a.winding = up ? 1 : -1;
  const std::int64_t dv = a.hi_v - lo_v;
  a.d = step * dv;
  const double inv_d = 1.0 / static_cast<double>(a.d);  // one divide serves both quotients
  floor_divmod(du * step, a.d, inv_d, a.iq, a.ir);
  floor_divmod(lo_u * dv + du * (sv - lo_v) - off * dv, a.d, inv_d, a.q, a.r);
  return a;
}

struct Event {
  std::int64_t k;
  int winding;
};

struct Pending {
  std::int32_t lo_v;
  std::int32_t edge;
};

struct ScanlineScratch {
  std::vector<Pending> pending;  // sorted by lo_v
  std::vector<ActiveEdge> active;
  std::vector<Event> events;
  std::vector<std::int32_t> counts;  // per pixel column, anti-aliased mode
};

// dst[i] = max(dst[i], value) for i in [0, n): the hard-mode span write.
inline void fill_max(float* __restrict dst, std::int64_t n, float value) {
  for (std::int64_t i = 0; i < n; ++i) dst[i] = std::max(dst[i], value);
}

template <typename T, typename Less>
void insertion_sort(std::vector<T>& v, Less less) {
  for (std::size_t i = 1; i < v.size(); ++i) {
    T x = v[i];
    std::size_t j = i;
    for (; j > 0 && less(x, v[j - 1]); --j) v[j] = v[j - 1];
    v[j] = x;
  }
}

// Adds 1 to counts[j / kSpa] for every sample column j in [a, b).
template <int kSpa>
inline void add_samples(std::int32_t* __restrict counts, std::int64_t a, std::int64_t b) {
  const std::int64_t c0 = a / kSpa, c1 = (b - 1) / kSpa;  // a, b >= 0
  if (c0 == c1) {
    counts[c0] += static_cast<std::int32_t>(b - a);
    return;
  }
  counts[c0] += static_cast<std::int32_t>(kSpa * (c0 + 1) - a);
  for (std::int64_t c = c0 + 1; c < c1; ++c) counts[c] += kSpa;
  counts[c1] += static_cast<std::int32_t>(b - kSpa * c1);
}

template <int kSpa>
void scan_primitive(const PreparedRaster& pr, const RasterPrimitive& p, TensorViewF out, ScanlineScratch& s) {
  constexpr bool kHard = kSpa == 1;
  constexpr int spa = kSpa;
  const std::int64_t step = kSubpixelOne / spa;
  const std::int64_t off = step / 2;
  const std::int64_t total = static_cast<std::int64_t>(pr.grid.cols) * spa;
  const float inv = 1.0f / static_cast<float>(spa * spa);
  const RasterEdge* edges = pr.edges.data() + p.first_edge;
  const float value = p.value;  // a local: stores to the raster cannot alias it

  s.pending.clear();
  s.active.clear();
  for (int k = 0; k < p.edge_count; ++k) s.pending.push_back({std::min(edges[k].v0, edges[k].v1), k});
  std::sort(s.pending.begin(), s.pending.end(), [](const Pending& a, const Pending& b) { return a.lo_v < b.lo_v; });
  std::size_t next = 0;
  if constexpr (!kHard) {
    if (s.counts.size() < static_cast<std::size_t>(pr.grid.cols)) s.counts.assign(static_cast<std::size_t>(pr.grid.cols), 0);
  }

  for (int row = p.row0; row <= p.row1; ++row) {
    float* dst = out.row(0, p.channel, row);
    std::int64_t touch_lo = total, touch_hi = 0;  // sample columns touched in this pixel row
    // Covered sample columns [a, b) of the current sample row.
    auto emit_span = [&](std::int64_t a, std::int64_t b) {
      if constexpr (kHard) {
        fill_max(dst + a, b - a, value);
      } else {
        add_samples<kSpa>(s.counts.data(), a, b);
        touch_lo = std::min(touch_lo, a);
        touch_hi = std::max(touch_hi, b);
      }
    };
    for (int i = 0; i < spa; ++i) {
      const std::int64_t sv = sample_position(row, i, spa);
      // Retire finished edges, step the rest, bring in new ones.
      ActiveEdge* act = s.active.data();
      const std::size_t n_active = s.active.size();
      std::size_t kept = 0;
      for (std::size_t a = 0; a < n_active; ++a) {
        if (act[a].hi_v <= sv) continue;
        ActiveEdge e = act[a];
        e.step();
        act[kept++] = e;
      }
      s.active.resize(kept);
      while (next < s.pending.size() && s.pending[next].lo_v <= sv) {
        const RasterEdge& e = edges[s.pending[next++].edge];
        if (std::max(e.v0, e.v1) <= sv) continue;  // lies entirely between two sample rows
        s.active.push_back(start_edge(e, sv, step, off));
      }
      if (s.active.empty()) continue;
      if (s.active.size() == 2) {  // the common case (convex rows): one span, no sort
        const ActiveEdge& e0 = s.active[0];
        const ActiveEdge& e1 = s.active[1];
        if (e0.winding + e1.winding == 0) {
          std::int64_t a = std::clamp<std::int64_t>(e0.k(), 0, total);
          std::int64_t b = std::clamp<std::int64_t>(e1.k(), 0, total);
          if (a > b) std::swap(a, b);
          if (a < b) emit_span(a, b);
          continue;
        }
      }
      s.events.clear();
      int winding = 0;
      for (const ActiveEdge& a : s.active) {
        s.events.push_back({std::clamp<std::int64_t>(a.k(), 0, total), a.winding});
        winding += a.winding;
      }
      insertion_sort(s.events, [](const Event& a, const Event& b) { return a.k < b.k; });
      // Samples J < events[0].k are left of every crossing: winding = sum of all.
      std::int64_t pos = 0;
      for (const Event& e : s.events) {
        if (winding != 0 && e.k > pos) emit_span(pos, e.k);
        winding -= e.winding;
        pos = e.k;
      }
    }
    if constexpr (!kHard) {  // write this pixel row's coverage and reset its counts
      std::int32_t* counts = s.counts.data();
      float* __restrict row_out = dst;
      for (std::int64_t c = touch_lo / spa; c < (touch_hi + spa - 1) / spa; ++c) {
        // A select, not a branch: uncovered pixels keep whatever the output holds.
        const float v = counts[c] ? value * (static_cast<float>(counts[c]) * inv) : -INFINITY;
        row_out[c] = std::max(row_out[c], v);
        counts[c] = 0;
      }
    }
  }
}

}  // namespace

void rasterize_cpu(const PreparedRaster& prepared, TensorViewF out) {
  check_output(prepared, out);
  thread_local ScanlineScratch scratch;
  for (const RasterPrimitive& p : prepared.primitives) {
    switch (prepared.samples_per_axis) {
      case 1: scan_primitive<1>(prepared, p, out, scratch); break;
      case 2: scan_primitive<2>(prepared, p, out, scratch); break;
      default: scan_primitive<4>(prepared, p, out, scratch); break;
    }
  }
}

void rasterize_cpu_bruteforce(const PreparedRaster& prepared, TensorViewF out) {
  check_output(prepared, out);
  const int spa = prepared.samples_per_axis;
  const float inv = 1.0f / static_cast<float>(spa * spa);
  for (const RasterPrimitive& p : prepared.primitives) {
    for (int row = p.row0; row <= p.row1; ++row) {
      for (int col = p.col0; col <= p.col1; ++col) {
        int inside = 0;
        for (int i = 0; i < spa; ++i) {
          for (int j = 0; j < spa; ++j) {
            inside += sample_winding(prepared, p, sample_position(col, j, spa), sample_position(row, i, spa)) != 0;
          }
        }
        if (inside) {
          float& d = out.at(0, p.channel, row, col);
          d = std::max(d, p.value * (static_cast<float>(inside) * inv));
        }
      }
    }
  }
}

}  // namespace hoplan::kernels
