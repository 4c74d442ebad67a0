#pragma once
// Planar geometry over the map frame (metres, radians): the small pure functions the
// scene model, the synthetic world and the features share.
#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <span>
#include <vector>

#include "kernels/grid.h"

// Vector arithmetic on the kernels' point type, declared in its namespace so argument-
// dependent lookup finds it everywhere.
namespace hoplan::kernels {
inline Vec2 operator+(Vec2 a, Vec2 b) { return {a.x + b.x, a.y + b.y}; }
inline Vec2 operator-(Vec2 a, Vec2 b) { return {a.x - b.x, a.y - b.y}; }
inline Vec2 operator*(double s, Vec2 a) { return {s * a.x, s * a.y}; }
}  // namespace hoplan::kernels

namespace hoplan::scene {

using Point = kernels::Vec2;
using Polyline = std::vector<Point>;
using Polygon = std::vector<Point>;  // outer ring, implicitly closed (no repeated first point)

struct Pose {
  double x = 0.0;
  double y = 0.0;
  double heading = 0.0;  // radians, counter-clockwise from +x
  Point point() const { return {x, y}; }
};

inline double wrap_angle(double a) {
  // (-pi, pi]. Most angles are in range already, and remainder() leaves those exactly as
  // they are (|a / 2pi| <= 0.5 rounds to 0, the tie at pi to even): skip its cost there.
  if (a > -std::numbers::pi && a <= std::numbers::pi) return a;
  a = std::remainder(a, 2.0 * std::numbers::pi);
  return a <= -std::numbers::pi ? a + 2.0 * std::numbers::pi : a;
}

inline double dot(Point a, Point b) { return a.x * b.x + a.y * b.y; }
inline double cross(Point a, Point b) { return a.x * b.y - a.y * b.x; }
// sqrt(x^2 + y^2), not std::hypot: map coordinates are far from overflow, and hypot's
// extra care costs several times the square root in the world's hot loops.
inline double norm(Point a) { return std::sqrt(a.x * a.x + a.y * a.y); }
inline double distance(Point a, Point b) { return norm(a - b); }

// Frame changes: `frame` is a pose in the outer frame; local x forward, y left.
// `facing` = (cos, sin) of frame.heading, for callers that keep it per pose.
inline Point to_local(const Pose& frame, Point facing, Point p) {
  const double dx = p.x - frame.x, dy = p.y - frame.y;
  return {facing.x * dx + facing.y * dy, -facing.y * dx + facing.x * dy};
}
inline Point to_local(const Pose& frame, Point p) {
  return to_local(frame, {std::cos(frame.heading), std::sin(frame.heading)}, p);
}
inline Point to_global(const Pose& frame, Point p) {
  const double c = std::cos(frame.heading), s = std::sin(frame.heading);
  return {frame.x + c * p.x - s * p.y, frame.y + s * p.x + c * p.y};
}
inline Pose to_local(const Pose& frame, const Pose& p) {
  const Point q = to_local(frame, p.point());
  return {q.x, q.y, wrap_angle(p.heading - frame.heading)};
}

struct Aabb {
  double x0 = INFINITY, y0 = INFINITY, x1 = -INFINITY, y1 = -INFINITY;
  void add(Point p) {
    x0 = std::min(x0, p.x), y0 = std::min(y0, p.y);
    x1 = std::max(x1, p.x), y1 = std::max(y1, p.y);
  }
  bool empty() const { return !(x0 <= x1 && y0 <= y1); }
  bool intersects(const Aabb& o) const { return x0 <= o.x1 && o.x0 <= x1 && y0 <= o.y1 && o.y0 <= y1; }
  double distance_to(Point p) const {
    const double dx = std::max({x0 - p.x, 0.0, p.x - x1});
    const double dy = std::max({y0 - p.y, 0.0, p.y - y1});
    return std::hypot(dx, dy);
  }
};
Aabb bounds(std::span<const Point> points);

// Even-odd point-in-polygon (points on an edge may go either way).
bool contains(std::span<const Point> polygon, Point p);
double distance_to_segment(Point p, Point a, Point b);
double distance_to_polyline(std::span<const Point> line, Point p);
// 0 inside, else the distance to the boundary.
double distance_to_polygon(std::span<const Point> polygon, Point p);
double signed_area(std::span<const Point> polygon);  // > 0 counter-clockwise

// Oriented boxes: centre pose, length along the heading, width across.
std::array<Point, 4> box_corners(const Pose& center, double length, double width);
bool boxes_overlap(const std::array<Point, 4>& a, const std::array<Point, 4>& b);
// Smallest distance between two polygons (0 when they overlap or one holds the other).
// Exact for any simple polygons, convex or not.
double convex_distance(std::span<const Point> a, std::span<const Point> b);
// Smallest distance between an open polyline and a polygon (0 when they meet).
double polyline_polygon_distance(std::span<const Point> line, std::span<const Point> polygon);

// Sutherland-Hodgman clip of a polygon to a box (the result may be empty).
Polygon clip_polygon(std::span<const Point> polygon, const Aabb& box);
// The same into `out`, with `scratch` for the passes in between: both keep their storage,
// so a caller that reuses them allocates nothing once they are large enough.
void clip_polygon_into(std::span<const Point> polygon, const Aabb& box, Polygon& out, Polygon& scratch);
// The runs of a polyline whose segments meet the box, each run whole (not cut at the
// box edge: a renderer clips pixels itself; this only drops what cannot be seen).
std::vector<Polyline> clip_polyline(std::span<const Point> line, const Aabb& box);
// The same runs, each handed to f as a span of `line` (a run is a stretch of its points).
template <class F>
void for_each_clipped_run(std::span<const Point> line, const Aabb& box, F&& f) {
  std::size_t first = 0, count = 0;  // the run so far: line[first, first + count)
  for (std::size_t i = 0; i + 1 < line.size(); ++i) {
    Aabb seg;
    seg.add(line[i]), seg.add(line[i + 1]);
    if (seg.intersects(box)) {
      if (count == 0) first = i, count = 1;
      ++count;
    } else if (count > 0) {
      f(line.subspan(first, count));
      count = 0;
    }
  }
  if (count > 0) f(line.subspan(first, count));
}

// Arc-length parametrisation of a polyline.
double polyline_length(std::span<const Point> line);
// Pose at arc length s (clamped to [0, length]); heading of the segment there.
Pose pose_at(std::span<const Point> line, double s);
struct Projection {
  double arc = 0.0;      // arc length of the nearest point
  double lateral = 0.0;  // signed distance, > 0 left of the direction of travel
  double distance = 0.0;
};
Projection project(std::span<const Point> line, Point p);
// A polyline offset sideways by `d` (> 0 to the left), vertex normals averaged.
Polyline offset_polyline(std::span<const Point> line, double d);
// Douglas-Peucker: drops vertices closer than `tolerance` to the simplified line.
Polyline simplify(std::span<const Point> line, double tolerance);
// The sharpest vertex of a polyline: its turn angle over the mean of its two segments,
// and its index (the first of equal peaks).
struct CurvaturePeak {
  double curvature = 0.0;
  size_t vertex = 0;
};
CurvaturePeak peak_curvature(std::span<const Point> line);

// Resample a polyline every `step` metres (keeps both ends).
Polyline resample(std::span<const Point> line, double step);

}  // namespace hoplan::scene
