#include "host/scene/geometry.h"

#include <algorithm>
#include <limits>

namespace hoplan::scene {

Aabb bounds(std::span<const Point> points) {
  Aabb b;
  for (const Point& p : points) b.add(p);
  return b;
}

bool contains(std::span<const Point> polygon, Point p) {
  bool inside = false;
  const size_t n = polygon.size();
  for (size_t i = 0, j = n - 1; i < n; j = i++) {
    const Point a = polygon[i], b = polygon[j];
    if ((a.y > p.y) != (b.y > p.y)) {
      const double x = a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y);
      if (p.x < x) inside = !inside;
    }
  }
  return inside;
}

double distance_to_segment(Point p, Point a, Point b) {
  const Point ab = b - a;
  const double len2 = dot(ab, ab);
  const double t = len2 > 0.0 ? std::clamp(dot(p - a, ab) / len2, 0.0, 1.0) : 0.0;
  return distance(p, a + t * ab);
}

double distance_to_polyline(std::span<const Point> line, Point p) {
  if (line.empty()) return std::numeric_limits<double>::infinity();
  if (line.size() == 1) return distance(p, line[0]);
  double best = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i + 1 < line.size(); ++i) best = std::min(best, distance_to_segment(p, line[i], line[i + 1]));
  return best;
}

double distance_to_polygon(std::span<const Point> polygon, Point p) {
  if (polygon.size() < 3) return distance_to_polyline(polygon, p);
  if (contains(polygon, p)) return 0.0;
  double best = std::numeric_limits<double>::infinity();
  const size_t n = polygon.size();
  for (size_t i = 0; i < n; ++i) best = std::min(best, distance_to_segment(p, polygon[i], polygon[(i + 1) % n]));
  return best;
}

double signed_area(std::span<const Point> polygon) {
  double a = 0.0;
  const size_t n = polygon.size();
  for (size_t i = 0; i < n; ++i) a += cross(polygon[i], polygon[(i + 1) % n]);
  return 0.5 * a;
}

std::array<Point, 4> box_corners(const Pose& c, double length, double width) {
  const double hl = 0.5 * length, hw = 0.5 * width;
  return {to_global(c, {hl, hw}), to_global(c, {-hl, hw}), to_global(c, {-hl, -hw}), to_global(c, {hl, -hw})};
}

namespace {
// Separating axis test over the edge normals of both convex quads.
bool separated_on_axes(const std::array<Point, 4>& a, const std::array<Point, 4>& b) {
  for (int i = 0; i < 4; ++i) {
    const Point e = a[(i + 1) % 4] - a[i];
    const Point n{-e.y, e.x};
    double amin = INFINITY, amax = -INFINITY, bmin = INFINITY, bmax = -INFINITY;
    for (const Point& p : a) amin = std::min(amin, dot(n, p)), amax = std::max(amax, dot(n, p));
    for (const Point& p : b) bmin = std::min(bmin, dot(n, p)), bmax = std::max(bmax, dot(n, p));
    if (amax < bmin || bmax < amin) return true;
  }
  return false;
}

bool segments_intersect(Point a, Point b, Point c, Point d) {
  const double d1 = cross(b - a, c - a), d2 = cross(b - a, d - a);
  const double d3 = cross(d - c, a - c), d4 = cross(d - c, b - c);
  return ((d1 > 0) != (d2 > 0)) && ((d3 > 0) != (d4 > 0));
}
}  // namespace

bool boxes_overlap(const std::array<Point, 4>& a, const std::array<Point, 4>& b) {
  return !separated_on_axes(a, b) && !separated_on_axes(b, a);
}

double convex_distance(std::span<const Point> a, std::span<const Point> b) {
  const size_t na = a.size(), nb = b.size();
  for (size_t i = 0; i < na; ++i)
    for (size_t j = 0; j < nb; ++j)
      if (segments_intersect(a[i], a[(i + 1) % na], b[j], b[(j + 1) % nb])) return 0.0;
  if ((nb >= 3 && contains(b, a[0])) || (na >= 3 && contains(a, b[0]))) return 0.0;
  double best = INFINITY;
  for (size_t i = 0; i < na; ++i)
    for (size_t j = 0; j < nb; ++j) {
      best = std::min(best, distance_to_segment(a[i], b[j], b[(j + 1) % nb]));
      best = std::min(best, distance_to_segment(b[j], a[i], a[(i + 1) % na]));
    }
  return best;
}

double polyline_polygon_distance(std::span<const Point> line, std::span<const Point> polygon) {
  const size_t nl = line.size(), np = polygon.size();
  if (nl == 0 || np == 0) return INFINITY;
  for (size_t i = 0; i + 1 < nl; ++i)
    for (size_t j = 0; j < np; ++j)
      if (segments_intersect(line[i], line[i + 1], polygon[j], polygon[(j + 1) % np])) return 0.0;
  // No crossing: the line lies wholly inside or wholly outside.
  if (np >= 3 && contains(polygon, line[0])) return 0.0;
  double best = INFINITY;
  for (size_t i = 0; i < nl; ++i)
    for (size_t j = 0; j < np; ++j) best = std::min(best, distance_to_segment(line[i], polygon[j], polygon[(j + 1) % np]));
  for (size_t i = 0; i + 1 < nl; ++i)
    for (size_t j = 0; j < np; ++j) best = std::min(best, distance_to_segment(polygon[j], line[i], line[i + 1]));
  return best;
}

Polygon clip_polygon(std::span<const Point> polygon, const Aabb& box) {
  Polygon out, scratch;
  clip_polygon_into(polygon, box, out, scratch);
  return out;
}

void clip_polygon_into(std::span<const Point> polygon, const Aabb& box, Polygon& out, Polygon& scratch) {
  out.assign(polygon.begin(), polygon.end());
  // Clip against x >= x0, x <= x1, y >= y0, y <= y1 in turn, out -> scratch, then swapped.
  auto clip = [&](auto inside, auto cut) {
    scratch.clear();
    const size_t n = out.size();
    for (size_t i = 0; i < n; ++i) {
      const Point a = out[i], b = out[(i + 1) % n];
      const bool ia = inside(a), ib = inside(b);
      if (ia) scratch.push_back(a);
      if (ia != ib) scratch.push_back(cut(a, b));
    }
    std::swap(out, scratch);
  };
  auto at_x = [](Point a, Point b, double x) { return Point{x, a.y + (b.y - a.y) * (x - a.x) / (b.x - a.x)}; };
  auto at_y = [](Point a, Point b, double y) { return Point{a.x + (b.x - a.x) * (y - a.y) / (b.y - a.y), y}; };
  clip([&](Point p) { return p.x >= box.x0; }, [&](Point a, Point b) { return at_x(a, b, box.x0); });
  if (out.size() >= 3) clip([&](Point p) { return p.x <= box.x1; }, [&](Point a, Point b) { return at_x(a, b, box.x1); });
  if (out.size() >= 3) clip([&](Point p) { return p.y >= box.y0; }, [&](Point a, Point b) { return at_y(a, b, box.y0); });
  if (out.size() >= 3) clip([&](Point p) { return p.y <= box.y1; }, [&](Point a, Point b) { return at_y(a, b, box.y1); });
  if (out.size() < 3) out.clear();
}

std::vector<Polyline> clip_polyline(std::span<const Point> line, const Aabb& box) {
  std::vector<Polyline> runs;
  for_each_clipped_run(line, box, [&](std::span<const Point> run) { runs.emplace_back(run.begin(), run.end()); });
  return runs;
}

double polyline_length(std::span<const Point> line) {
  double s = 0.0;
  for (size_t i = 0; i + 1 < line.size(); ++i) s += distance(line[i], line[i + 1]);
  return s;
}

Pose pose_at(std::span<const Point> line, double s) {
  if (line.size() < 2) return line.empty() ? Pose{} : Pose{line[0].x, line[0].y, 0.0};
  s = std::max(s, 0.0);
  for (size_t i = 0; i + 1 < line.size(); ++i) {
    const Point d = line[i + 1] - line[i];
    const double len = norm(d);
    if (s <= len || i + 2 == line.size()) {
      const double t = len > 0.0 ? std::min(s / len, 1.0) : 0.0;
      return {line[i].x + t * d.x, line[i].y + t * d.y, std::atan2(d.y, d.x)};
    }
    s -= len;
  }
  return {};
}

Projection project(std::span<const Point> line, Point p) {
  Projection best{0.0, 0.0, std::numeric_limits<double>::infinity()};
  double arc = 0.0;
  for (size_t i = 0; i + 1 < line.size(); ++i) {
    const Point a = line[i], ab = line[i + 1] - a;
    const double len2 = dot(ab, ab), len = std::sqrt(len2);
    const double t = len2 > 0.0 ? std::clamp(dot(p - a, ab) / len2, 0.0, 1.0) : 0.0;
    const double d = distance(p, a + t * ab);
    if (d < best.distance) {
      const double side = cross(ab, p - a);
      best = {arc + t * len, side >= 0.0 ? d : -d, d};
    }
    arc += len;
  }
  return best;
}

Polyline offset_polyline(std::span<const Point> line, double d) {
  Polyline out;
  out.reserve(line.size());
  const size_t n = line.size();
  for (size_t i = 0; i < n; ++i) {
    const Point t0 = i > 0 ? line[i] - line[i - 1] : line[i + 1] - line[i];
    const Point t1 = i + 1 < n ? line[i + 1] - line[i] : line[i] - line[i - 1];
    const Point u0 = (1.0 / norm(t0)) * t0, u1 = (1.0 / norm(t1)) * t1;
    Point m = u0 + u1;
    const double mn = norm(m);
    m = mn > 1e-12 ? (1.0 / mn) * m : u1;
    const Point normal{-m.y, m.x};
    // Miter length keeps the offset distance constant across the joint.
    const double c = std::max(dot(normal, Point{-u1.y, u1.x}), 0.2);
    out.push_back(line[i] + (d / c) * normal);
  }
  return out;
}

Polyline simplify(std::span<const Point> line, double tolerance) {
  if (line.size() < 3) return Polyline(line.begin(), line.end());
  std::vector<char> keep(line.size(), 0);
  keep.front() = keep.back() = 1;
  std::vector<std::pair<size_t, size_t>> stack{{0, line.size() - 1}};
  while (!stack.empty()) {
    const auto [a, b] = stack.back();
    stack.pop_back();
    double worst = -1.0;
    size_t at = a;
    for (size_t i = a + 1; i < b; ++i) {
      const double d = distance_to_segment(line[i], line[a], line[b]);
      if (d > worst) worst = d, at = i;
    }
    if (worst > tolerance) {
      keep[at] = 1;
      stack.push_back({a, at});
      stack.push_back({at, b});
    }
  }
  Polyline out;
  for (size_t i = 0; i < line.size(); ++i)
    if (keep[i]) out.push_back(line[i]);
  return out;
}

Polyline resample(std::span<const Point> line, double step) {
  const double total = polyline_length(line);
  const int n = std::max(1, static_cast<int>(std::ceil(total / step)));
  Polyline out;
  out.reserve(static_cast<size_t>(n) + 1);
  if (line.size() < 2) {
    for (int i = 0; i <= n; ++i) out.push_back(pose_at(line, total * i / n).point());
    return out;
  }
  // pose_at for each sample, with each segment's length computed once: the same
  // subtractions in the same order, so the same bits (a running offset would round
  // differently). Still a walk from the start per sample, but one subtraction a step.
  std::vector<double> len(line.size() - 1);
  for (size_t k = 0; k < len.size(); ++k) len[k] = norm(line[k + 1] - line[k]);
  for (int i = 0; i <= n; ++i) {
    double s = std::max(total * i / n, 0.0);
    size_t k = 0;
    while (!(s <= len[k] || k + 2 == line.size())) s -= len[k++];
    const Point d = line[k + 1] - line[k];
    const double t = len[k] > 0.0 ? std::min(s / len[k], 1.0) : 0.0;
    out.push_back({line[k].x + t * d.x, line[k].y + t * d.y});
  }
  return out;
}

CurvaturePeak peak_curvature(std::span<const Point> line) {
  CurvaturePeak peak;
  for (size_t i = 1; i + 1 < line.size(); ++i) {
    const Point a = line[i] - line[i - 1], b = line[i + 1] - line[i];
    const double k = std::abs(std::atan2(cross(a, b), dot(a, b))) / (0.5 * (norm(a) + norm(b)));
    if (k > peak.curvature) peak = {k, i};
  }
  return peak;
}

}  // namespace hoplan::scene
