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

PixelPoint to_pixel_checked(const GridSpec& grid, Vec2 p, const char* kind, std::size_t index,
                            std::size_t point) {
  if (!std::isfinite(p.x) || !std::isfinite(p.y)) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "(x=%g, y=%g)", p.x, p.y);
    fail(describe(kind, index) + ", point " + std::to_string(point) +
         ": coordinate is NaN or infinite " + buf);
  }
  const Vec2 uv = grid.to_pixel(p);
  if (std::abs(uv.x) > kMaxPixelCoordinate || std::abs(uv.y) > kMaxPixelCoordinate) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "(x=%g, y=%g)", p.x, p.y);
    fail(describe(kind, index) + ", point " + std::to_string(point) + " " + buf +
         " is more than 1e12 pixels from the grid");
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
    clip_half_plane(contour, a_, true, -g, true);
    clip_half_plane(a_, b_, true, grid_.cols + g, false);
    clip_half_plane(b_, a_, false, -g, true);
    clip_half_plane(a_, b_, false, grid_.rows + g, false);
    if (b_.size() < 3) return;
    snapped_.clear();
    for (const PixelPoint& p : b_) {
      snapped_.push_back({static_cast<std::int32_t>(std::llround(p.u * kSubpixelOne)),
                          static_cast<std::int32_t>(std::llround(p.v * kSubpixelOne))});
    }
    const std::size_t n = snapped_.size();
    for (std::size_t i = 0; i < n; ++i) {
      const auto& p = snapped_[i];
      const auto& q = snapped_[(i + 1) % n];
      current_.col0 = std::min(current_.col0, p[0]);
      current_.col1 = std::max(current_.col1, p[0]);
      current_.row0 = std::min(current_.row0, p[1]);
      current_.row1 = std::max(current_.row1, p[1]);
      if (p[1] == q[1]) continue;  // horizontal: never changes a winding number
      out_.edges.push_back({p[0], p[1], q[0], q[1]});
      ++current_.edge_count;
    }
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

void add_polyline_pieces(const Contour& pts, double half_width, Builder& builder, Contour& piece) {
  // Directions and normals of the non-degenerate segments.
  struct Segment {
    PixelPoint a, b, n;
  };
  std::vector<Segment> segs;
  segs.reserve(pts.size());
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    const double du = pts[i + 1].u - pts[i].u;
    const double dv = pts[i + 1].v - pts[i].v;
    const double len = std::hypot(du, dv);
    if (!(len > 0.0)) continue;
    segs.push_back({pts[i], pts[i + 1], {-dv / len * half_width, du / len * half_width}});
  }
  auto emit = [&](std::initializer_list<PixelPoint> ps) {
    piece.assign(ps);
    const double area = signed_area2(piece);
    if (area == 0.0) return;
    if (area < 0.0) std::reverse(piece.begin(), piece.end());  // one orientation: union
    builder.add_contour(piece);
  };
  for (std::size_t i = 0; i < segs.size(); ++i) {
    const Segment& s = segs[i];
    emit({{s.a.u + s.n.u, s.a.v + s.n.v},
          {s.b.u + s.n.u, s.b.v + s.n.v},
          {s.b.u - s.n.u, s.b.v - s.n.v},
          {s.a.u - s.n.u, s.a.v - s.n.v}});
    if (i + 1 < segs.size()) {  // bevel joins on both sides; the inner one is redundant
      const PixelPoint p = s.b;
      const PixelPoint n0 = s.n;
      const PixelPoint n1 = segs[i + 1].n;
      emit({p, {p.u + n0.u, p.v + n0.v}, {p.u + n1.u, p.v + n1.v}});
      emit({p, {p.u - n1.u, p.v - n1.v}, {p.u - n0.u, p.v - n0.v}});
    }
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
  Contour contour;
  Contour piece;
  for (std::size_t i = 0; i < scene.polygons.size(); ++i) {
    const RasterPolygon& poly = scene.polygons[i];
    check_primitive("polygon", i, poly.channel, channels, poly.value);
    contour.clear();
    for (std::size_t k = 0; k < poly.points.size(); ++k) {
      contour.push_back(to_pixel_checked(grid, poly.points[k], "polygon", i, k));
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
      contour.push_back(to_pixel_checked(grid, line.points[k], "polyline", i, k));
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
      contour.push_back(to_pixel_checked(grid, p, "box", i, static_cast<std::size_t>(k)));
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

// An edge being stepped down the sample rows. For sample row position sv, the samples
// strictly left of the edge's crossing are the sample columns J < k with
//   k = ceil(M / D),  M = lo_u*dv + du*(sv - lo_v) - off*dv,  D = step*dv,
// which is sample_winding's inequality solved for J. M grows by du*step per sample row,
// so k is stepped exactly as quotient + remainder, with no division per row.
struct ActiveEdge {
  std::int64_t lo_u, du, dv;
  std::int32_t lo_v, hi_v;
  int winding;
  std::int64_t q, r, d;  // M = q*D + r with 0 <= r < D (D = d)
  std::int64_t iq, ir;   // per-row increment of M, as quotient and remainder

  std::int64_t k() const { return q + (r > 0 ? 1 : 0); }
  void start(std::int64_t sv, std::int64_t off) {
    const std::int64_t m = lo_u * dv + du * (sv - lo_v) - off * dv;
    q = floor_div(m, d);
    r = m - q * d;
  }
  void step() {
    q += iq;
    r += ir;
    if (r >= d) {
      ++q;
      r -= d;
    }
  }
};

struct Event {
  std::int64_t k;
  int winding;
};

struct ScanlineScratch {
  std::vector<ActiveEdge> pending;  // sorted by lo_v
  std::vector<ActiveEdge> active;
  std::vector<Event> events;
  std::vector<std::int32_t> counts;  // per pixel column, anti-aliased mode
};

ActiveEdge make_edge(const RasterEdge& e, std::int64_t step) {
  const bool up = e.v0 < e.v1;
  ActiveEdge a{};
  a.lo_u = up ? e.u0 : e.u1;
  a.lo_v = up ? e.v0 : e.v1;
  a.hi_v = up ? e.v1 : e.v0;
  a.du = (up ? e.u1 : e.u0) - a.lo_u;
  a.dv = a.hi_v - a.lo_v;
  a.winding = up ? 1 : -1;
  a.d = step * a.dv;
  const std::int64_t inc = a.du * step;
  a.iq = floor_div(inc, a.d);
  a.ir = inc - a.iq * a.d;
  return a;
}

template <bool kHard>
void scan_primitive(const PreparedRaster& pr, const RasterPrimitive& p, TensorViewF out, ScanlineScratch& s) {
  const int spa = pr.samples_per_axis;
  const std::int64_t step = kSubpixelOne / spa;
  const std::int64_t off = step / 2;
  const std::int64_t total = static_cast<std::int64_t>(pr.grid.cols) * spa;
  const float inv = 1.0f / static_cast<float>(spa * spa);

  s.pending.clear();
  s.active.clear();
  for (int k = 0; k < p.edge_count; ++k) {
    s.pending.push_back(make_edge(pr.edges[static_cast<std::size_t>(p.first_edge + k)], step));
  }
  std::sort(s.pending.begin(), s.pending.end(),
            [](const ActiveEdge& a, const ActiveEdge& b) { return a.lo_v < b.lo_v; });
  std::size_t next = 0;
  if constexpr (!kHard) s.counts.assign(static_cast<std::size_t>(pr.grid.cols), 0);

  for (int row = p.row0; row <= p.row1; ++row) {
    float* dst = out.row(0, p.channel, row);
    for (int i = 0; i < spa; ++i) {
      const std::int64_t sv = sample_position(row, i, spa);
      // Retire finished edges, step the rest, bring in new ones.
      std::size_t kept = 0;
      for (ActiveEdge& a : s.active) {
        if (a.hi_v <= sv) continue;
        a.step();
        s.active[kept++] = a;
      }
      s.active.resize(kept);
      while (next < s.pending.size() && s.pending[next].lo_v <= sv) {
        ActiveEdge a = s.pending[next++];
        if (a.hi_v <= sv) continue;  // lies entirely between two sample rows
        a.start(sv, off);
        s.active.push_back(a);
      }
      if (s.active.empty()) continue;
      s.events.clear();
      int winding = 0;
      for (const ActiveEdge& a : s.active) {
        s.events.push_back({std::clamp<std::int64_t>(a.k(), 0, total), a.winding});
        winding += a.winding;
      }
      std::sort(s.events.begin(), s.events.end(), [](const Event& a, const Event& b) { return a.k < b.k; });
      // Samples J < events[0].k are left of every crossing: winding = sum of all.
      std::int64_t pos = 0;
      for (const Event& e : s.events) {
        if (winding != 0 && e.k > pos) {
          if constexpr (kHard) {
            for (std::int64_t j = pos; j < e.k; ++j) dst[j] = std::max(dst[j], p.value);
          } else {
            for (std::int64_t j = pos; j < e.k; ++j) ++s.counts[static_cast<std::size_t>(j / spa)];
          }
        }
        winding -= e.winding;
        pos = e.k;
      }
    }
    if constexpr (!kHard) {
      for (int c = p.col0; c <= p.col1; ++c) {
        std::int32_t& n = s.counts[static_cast<std::size_t>(c)];
        if (n) {
          dst[c] = std::max(dst[c], p.value * (static_cast<float>(n) * inv));
          n = 0;
        }
      }
    }
  }
}

}  // namespace

void rasterize_cpu(const PreparedRaster& prepared, TensorViewF out) {
  check_output(prepared, out);
  thread_local ScanlineScratch scratch;
  for (const RasterPrimitive& p : prepared.primitives) {
    if (prepared.samples_per_axis == 1) {
      scan_primitive<true>(prepared, p, out, scratch);
    } else {
      scan_primitive<false>(prepared, p, out, scratch);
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
