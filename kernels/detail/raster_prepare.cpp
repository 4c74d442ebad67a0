// The raster kernel's setup (both devices): validate the scene, transform it to pixels,
// clip, offset polylines and boxes into polygons, snap the edges to the fixed-point grid.
#include "kernels/raster.h"
#include "kernels/detail/scratch_impl.h"
#include "kernels/detail/simd.h"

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

// A primitive's points in pixel space, written field by field (a struct built on the stack
// and copied in costs a store-forwarding stall per point), then checked in one pass.
__attribute__((always_inline)) inline void to_pixels_checked(const GridSpec& grid, double inv_res, const std::vector<Vec2>& points, const char* kind,
                       std::size_t index, Contour& out) {
  const std::size_t n = points.size();
  out.resize(n);
  PixelPoint* dst = out.data();
  bool ok = true;
  for (std::size_t k = 0; k < n; ++k) {
    const Vec2 uv = grid.to_pixel(points[k], inv_res);
    dst[k].u = uv.x;
    dst[k].v = uv.y;
    ok &= std::abs(uv.x) <= kMaxPixelCoordinate && std::abs(uv.y) <= kMaxPixelCoordinate;
  }
  if (!ok) {  // name the first bad point
    for (std::size_t k = 0; k < n; ++k) to_pixel_checked(grid, inv_res, points[k], kind, index, k);
  }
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
  if (n == 0) return;
  out.reserve(n + n / 2 + 2);  // (a pass adds at most one point per edge that leaves the half-plane)
  bool prev_in = inside(in[n - 1]);
  for (std::size_t i = 0; i < n; ++i) {
    const PixelPoint& cur = in[i];
    const PixelPoint& prev = in[i == 0 ? n - 1 : i - 1];
    const bool cur_in = inside(cur);
    if (cur_in) {
      if (!prev_in) out.push_back(intersect(prev, cur));
      out.push_back(cur);
    } else if (prev_in) {
      out.push_back(intersect(prev, cur));
    }
    prev_in = cur_in;
  }
}

std::int64_t floor_div(std::int64_t a, std::int64_t b) {  // b > 0
  std::int64_t q = a / b;
  if ((a % b) != 0 && (a < 0)) --q;
  return q;
}

// The builder's clip buffers.
struct BuilderScratch {
  Contour a, b;
  std::vector<std::int32_t> snapped;    // a contour's points on the fixed-point grid, u and v interleaved
  std::vector<std::int32_t> next_slot;  // the channel sort's cursors
  std::vector<std::int32_t> piece_ends; // a primitive's pieces: one past each one's last edge
};

// Builds primitives and edges, in the caller's scratch so repeated calls reuse it.
class Builder {
 public:
  Builder(const GridSpec& grid, PreparedRaster& out, BuilderScratch& scratch)
      : grid_(grid), out_(out), a_(scratch.a), b_(scratch.b), snapped_(scratch.snapped),
        piece_ends_(scratch.piece_ends) {}

  // pieces: the primitive is added as quads (add_quads) that stay convex and wound one
  // way once snapped, so end() flags it as pieces (PreparedRaster::edge_flags) unless a
  // quad had to be clipped.
  void begin(int channel, float value, bool pieces = false) {
    current_ = RasterPrimitive{channel, static_cast<std::int32_t>(out_.edges.size()), 0, value,
                               INT32_MAX, INT32_MAX, INT32_MIN, INT32_MIN};
    pieces_ = pieces;
    piece_ends_.clear();
  }

  // Clip to the guard band, snap to fixed point, append the non-horizontal edges.
  void add_contour(const Contour& contour) { add_contour(contour.data(), contour.size()); }
  __attribute__((always_inline)) void add_contour(const PixelPoint* pts, std::size_t count) {
    if (count < 3) return;
    const double g = kGuardBandPx;
    const double lo_u = -g, hi_u = grid_.cols + g, lo_v = -g, hi_v = grid_.rows + g;
    double min_u = pts[0].u, max_u = min_u, min_v = pts[0].v, max_v = min_v;
    for (std::size_t i = 1; i < count; ++i) {
      min_u = std::min(min_u, pts[i].u);
      max_u = std::max(max_u, pts[i].u);
      min_v = std::min(min_v, pts[i].v);
      max_v = std::max(max_v, pts[i].v);
    }
    if (max_u < lo_u || min_u > hi_u || max_v < lo_v || min_v > hi_v) return;  // wholly outside
    if (min_u < lo_u || max_u > hi_u || min_v < lo_v || max_v > hi_v) {  // clip only when needed
      b_.assign(pts, pts + count);
      // Only against the sides the contour crosses (a pass against a side it lies within
      // would copy it unchanged).
      const auto clip = [&](bool needed, bool axis_u, double bound, bool keep_greater) {
        if (!needed) return;
        clip_half_plane(b_, a_, axis_u, bound, keep_greater);
        a_.swap(b_);
      };
      clip(min_u < lo_u, true, lo_u, true);
      clip(max_u > hi_u, true, hi_u, false);
      clip(min_v < lo_v, false, lo_v, true);
      clip(max_v > hi_v, false, hi_v, false);
      if (b_.size() < 3) return;
      pts = b_.data();
      count = b_.size();
    }
    // Snap every point first (a loop without branches the compiler vectorises), then
    // write edge i from point i to point i + 1; a horizontal edge is dropped by not
    // advancing the write position.
    std::int32_t* sp = snap_and_bound(pts, count, 2);
    sp[2 * count] = sp[0];  // the closing edge ends where the contour began
    sp[2 * count + 1] = sp[1];
    const std::size_t first = out_.edges.size();
    out_.edges.resize(first + count);
    RasterEdge* e = out_.edges.data() + first;
    std::size_t kept = 0;
    for (std::size_t i = 0; i < count; ++i) {
      e[kept] = {sp[2 * i], sp[2 * i + 1], sp[2 * i + 2], sp[2 * i + 3]};
      kept += sp[2 * i + 1] != sp[2 * i + 3];  // horizontal: never changes a winding number
    }
    out_.edges.resize(first + kept);
    current_.edge_count += static_cast<std::int32_t>(kept);
  }

  // Quads (4 points each, in order) as add_contour would add them one by one, with the
  // same edges in the same order: a polyline's pieces. Quads inside the guard band (all
  // but a few) are snapped and written in one pass with one resize; the others take
  // add_contour (clipped, or dropped when wholly outside).
  __attribute__((always_inline)) void add_quads(const PixelPoint* pts, std::size_t quads) {
    const double g = kGuardBandPx;
    const double lo_u = -g, hi_u = grid_.cols + g, lo_v = -g, hi_v = grid_.rows + g;
    std::size_t q = 0;
    while (q < quads) {
      // The run of quads from q that need no clipping.
      std::size_t end = q;
      for (; end < quads; ++end) {
        const PixelPoint* c = pts + 4 * end;
        const double min_u = std::min(std::min(c[0].u, c[1].u), std::min(c[2].u, c[3].u));
        const double max_u = std::max(std::max(c[0].u, c[1].u), std::max(c[2].u, c[3].u));
        const double min_v = std::min(std::min(c[0].v, c[1].v), std::min(c[2].v, c[3].v));
        const double max_v = std::max(std::max(c[0].v, c[1].v), std::max(c[2].v, c[3].v));
        // One branch a quad, not one a comparison.
        if (!((min_u >= lo_u) & (max_u <= hi_u) & (min_v >= lo_v) & (max_v <= hi_v))) break;
      }
      if (end > q) add_unclipped_quads(pts + 4 * q, end - q);
      if (end < quads) {
        pieces_ = false;  // a clipped (or dropped) quad: the primitive is scanned whole
        add_contour(pts + 4 * end, 4);
      }
      q = end + 1;
    }
  }

  // Round half away from zero to the fixed-point grid (|x| is bounded by the clip).
  static std::int32_t snap(double x) {
    const double t = x * kSubpixelOne;
    const auto i = static_cast<std::int32_t>(t);  // truncation, exact: |t| < 2^31
    const double frac = t - static_cast<double>(i);
    return i + static_cast<std::int32_t>(frac >= 0.5) - static_cast<std::int32_t>(frac <= -0.5);
  }

  // Turns the fixed-point extent into clamped pixel bounds; drops empty primitives.
  void end() {
    out_.edge_flags.resize(out_.edges.size(), 0);
    if (current_.edge_count == 0) {
      drop();
      return;
    }
    RasterPrimitive p = current_;
    p.col0 = static_cast<std::int32_t>(std::max<std::int64_t>(0, floor_div(p.col0, kSubpixelOne)));
    p.row0 = static_cast<std::int32_t>(std::max<std::int64_t>(0, floor_div(p.row0, kSubpixelOne)));
    p.col1 = static_cast<std::int32_t>(std::min<std::int64_t>(grid_.cols - 1, floor_div(p.col1, kSubpixelOne)));
    p.row1 = static_cast<std::int32_t>(std::min<std::int64_t>(grid_.rows - 1, floor_div(p.row1, kSubpixelOne)));
    if (p.col0 > p.col1 || p.row0 > p.row1) {
      drop();
      return;
    }
    if (pieces_) {
      std::uint8_t* flags = out_.edge_flags.data();
      flags[p.first_edge] |= PreparedRaster::kPieces;
      for (const std::int32_t e : piece_ends_) {
        if (e > p.first_edge) flags[e - 1] |= PreparedRaster::kPieceEnd;  // (a quad of horizontal edges only adds none)
      }
    }
    out_.primitives.push_back(p);
  }

 private:
  // Every point snapped to the fixed-point grid (u and v interleaved in snapped_, with
  // `spare` more slots), and the primitive's extent grown by them: a loop without branches
  // the compiler vectorises.
  __attribute__((always_inline)) std::int32_t* snap_and_bound(const PixelPoint* pts, std::size_t count, std::size_t spare) {
    snapped_.resize(2 * count + spare);
    std::int32_t* sp = snapped_.data();
    for (std::size_t i = 0; i < count; ++i) {
      sp[2 * i] = snap(pts[i].u);
      sp[2 * i + 1] = snap(pts[i].v);
    }
    std::int32_t col0 = current_.col0, col1 = current_.col1, row0 = current_.row0, row1 = current_.row1;
    for (std::size_t i = 0; i < count; ++i) {
      col0 = std::min(col0, sp[2 * i]);
      col1 = std::max(col1, sp[2 * i]);
      row0 = std::min(row0, sp[2 * i + 1]);
      row1 = std::max(row1, sp[2 * i + 1]);
    }
    current_.col0 = col0;
    current_.col1 = col1;
    current_.row0 = row0;
    current_.row1 = row1;
    return sp;
  }

  void drop() {
    out_.edges.resize(static_cast<std::size_t>(current_.first_edge));
    out_.edge_flags.resize(out_.edges.size());
  }

  __attribute__((always_inline)) void add_unclipped_quads(const PixelPoint* pts, std::size_t quads) {
    const std::size_t points = 4 * quads;
    const std::int32_t* sp = snap_and_bound(pts, points, 0);
    const std::size_t first = out_.edges.size();
    out_.edges.resize(first + points);
    RasterEdge* e = out_.edges.data() + first;
    std::size_t kept = 0;
    for (std::size_t q = 0; q < quads; ++q) {
      const std::int32_t* c = sp + 8 * q;
      for (int k = 0; k < 4; ++k) {
        const int n = (k + 1) & 3;  // the closing edge ends where the quad began
        e[kept] = {c[2 * k], c[2 * k + 1], c[2 * n], c[2 * n + 1]};
        kept += c[2 * k + 1] != c[2 * n + 1];  // horizontal: never changes a winding number
      }
      if (pieces_) piece_ends_.push_back(static_cast<std::int32_t>(first + kept));
    }
    out_.edges.resize(first + kept);
    current_.edge_count += static_cast<std::int32_t>(kept);
  }

  const GridSpec& grid_;
  PreparedRaster& out_;
  RasterPrimitive current_{};
  Contour& a_;
  Contour& b_;
  std::vector<std::int32_t>& snapped_;
  std::vector<std::int32_t>& piece_ends_;
  bool pieces_ = false;
};

// One rectangle per segment, all of one orientation so their nonzero union is exact.
// At interior joins each segment is extended by half the width along itself: the
// overlap of the two extended rectangles covers the outer corner at any angle (it
// contains the bevel triangle), with no extra primitives; the two ends stay butt.
__attribute__((always_inline)) inline void add_polyline_pieces(const Contour& pts, double half_width, Builder& builder, Contour& along, Contour& pieces) {
  if (!(half_width > 0.0) || pts.size() < 2) return;
  // Each segment's direction scaled to half the width, in one pass the compiler vectorises
  // (the square roots and divides then overlap instead of queueing one segment at a time).
  const std::size_t segments = pts.size() - 1;
  along.resize(segments);
  for (std::size_t i = 0; i < segments; ++i) {
    const double du = pts[i + 1].u - pts[i].u;
    const double dv = pts[i + 1].v - pts[i].v;
    const double len = std::sqrt(du * du + dv * dv);
    along[i].u = du / len * half_width;  // NaN for a zero-length segment: skipped below
    along[i].v = dv / len * half_width;
  }
  // Indices of the points that start a non-degenerate segment.
  std::size_t first = pts.size(), last = 0;
  for (std::size_t i = 0; i < segments; ++i) {
    if (pts[i + 1].u != pts[i].u || pts[i + 1].v != pts[i].v) {
      first = std::min(first, i);
      last = i;
    }
  }
  pieces.resize(4 * segments);
  std::size_t quads = 0;
  for (std::size_t i = first; i < segments && i <= last; ++i) {
    const double du = pts[i + 1].u - pts[i].u;
    const double dv = pts[i + 1].v - pts[i].v;
    if (!(du * du + dv * dv > 0.0)) continue;
    const double tu = along[i].u, tv = along[i].v;  // along, scaled
    const double nu = -tv, nv = tu;                  // normal, scaled: t turned a quarter towards +v
    const double back = i == first ? 0.0 : 1.0, ahead = i == last ? 0.0 : 1.0;
    const PixelPoint a{pts[i].u - back * tu, pts[i].v - back * tv};
    const PixelPoint b{pts[i + 1].u + ahead * tu, pts[i + 1].v + ahead * tv};
    // a - n, b - n, b + n, a + n: every piece wound the same way (the sense of the turn
    // from t to n), so the pieces' nonzero union is exact.
    PixelPoint* piece = pieces.data() + 4 * quads++;
    piece[0].u = a.u - nu;
    piece[0].v = a.v - nv;
    piece[1].u = b.u - nu;
    piece[1].v = b.v - nv;
    piece[2].u = b.u + nu;
    piece[2].v = b.v + nv;
    piece[3].u = a.u + nu;
    piece[3].v = a.v + nv;
  }
  builder.add_quads(pieces.data(), quads);
}

// Snapping moves each point of a quad by at most half a fixed-point unit on each axis. A
// rectangle with sides L and W (in those units) turns by L*W at each corner, and the moves
// change that by at most sqrt(2)*(L + W) + 2, which is less than L*W once L, W >= 4: every
// corner of the snapped quad then still turns the same way, so it stays convex and wound
// as the others. (Scanning the pieces one by one and taking the max is exact only then:
// a flipped sliver would cancel its neighbour's winding number where the max would not.)
// One unit of margin covers the rounding of the corners in double.
constexpr double kMinPieceSide = 5.0 / kSubpixelOne;  // pixels

// Whether every quad of the polyline has both sides of at least kMinPieceSide. A quad is
// its segment, extended at interior joins, by the width: the segment bounds its length.
bool pieces_survive_snapping(const Contour& pts, double width_px) {
  if (!(width_px >= kMinPieceSide)) return false;
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    const double du = pts[i + 1].u - pts[i].u, dv = pts[i + 1].v - pts[i].v;
    const double len2 = du * du + dv * dv;
    if (len2 > 0.0 && len2 < kMinPieceSide * kMinPieceSide) return false;  // (zero-length segments add no quad)
  }
  return true;
}

}  // namespace

struct RasterPrepareBuffers {
  BuilderScratch builder;
  Contour contour;
  Contour along;                           // polyline segments' scaled directions
  Contour pieces;                          // a polyline's quads, 4 points each
  std::vector<RasterPrimitive> by_channel;  // the counting sort's output
};
template class KernelScratch<RasterPrepareBuffers>;

HOPLAN_SIMD_CLONES void prepare_raster(const RasterScene& scene, const GridSpec& grid, int channels, Coverage coverage,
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
  out.edge_flags.clear();
  out.primitives.clear();

  std::optional<RasterPrepareScratch> local;
  auto& [scratch, contour, along, pieces, by_channel] = buffers_of(scratch_in, local);
  Builder builder(grid, out, scratch);
  const double inv_res = 1.0 / grid.resolution;
  for (std::size_t i = 0; i < scene.polygons.size(); ++i) {
    const RasterPolygon& poly = scene.polygons[i];
    check_primitive("polygon", i, poly.channel, channels, poly.value);
    to_pixels_checked(grid, inv_res, poly.points, "polygon", i, contour);
    builder.begin(poly.channel, poly.value);
    builder.add_contour(contour);
    builder.end();
  }
  for (std::size_t i = 0; i < scene.polylines.size(); ++i) {
    const RasterPolyline& line = scene.polylines[i];
    check_primitive("polyline", i, line.channel, channels, line.value);
    check_length("polyline", i, "width", line.width);
    to_pixels_checked(grid, inv_res, line.points, "polyline", i, contour);
    // Hard mode scans a polyline's quads as pieces (PreparedRaster::edge_flags) when
    // snapping cannot flip one: see kMinPieceSide.
    builder.begin(line.channel, line.value, coverage == Coverage::Hard && pieces_survive_snapping(contour, line.width / grid.resolution));
    add_polyline_pieces(contour, 0.5 * line.width / grid.resolution, builder, along, pieces);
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

  // Primitives in channel order, each channel's in the order they were given: a counting
  // sort (stable), skipped when they already come in order (the footprints' boxes do).
  out.channel_begin.assign(static_cast<std::size_t>(channels) + 1, 0);
  bool sorted = true;
  for (std::size_t i = 0; i < out.primitives.size(); ++i) {
    ++out.channel_begin[static_cast<std::size_t>(out.primitives[i].channel) + 1];
    sorted = sorted && (i == 0 || out.primitives[i - 1].channel <= out.primitives[i].channel);
  }
  for (int c = 0; c < channels; ++c) out.channel_begin[c + 1] += out.channel_begin[c];
  if (!sorted) {
    by_channel.resize(out.primitives.size());
    std::vector<std::int32_t>& next = scratch.next_slot;
    next.assign(out.channel_begin.begin(), out.channel_begin.end() - 1);
    for (const RasterPrimitive& p : out.primitives) by_channel[static_cast<std::size_t>(next[p.channel]++)] = p;
    out.primitives.swap(by_channel);
  }
}

PreparedRaster prepare_raster(const RasterScene& scene, const GridSpec& grid, int channels, Coverage coverage) {
  PreparedRaster out;
  prepare_raster(scene, grid, channels, coverage, out);
  return out;
}

}  // namespace hoplan::kernels
