#include "host/scene/path.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace hoplan::scene {

Path::Path(const Map& map, std::vector<MapId> elements) : elements_(std::move(elements)) {
  Polyline raw;
  double arc = 0.0;
  for (size_t k = 0; k < elements_.size(); ++k) {
    const Polyline* line = map.baseline(elements_[k]);
    if (!line || line->size() < 2) throw std::invalid_argument("path: element " + std::to_string(elements_[k]) + " is not a lane or lane connector");
    if (!raw.empty() && distance(raw.back(), line->front()) > 1.0)
      throw std::invalid_argument("path: element " + std::to_string(elements_[k]) + " does not start where " +
                                  std::to_string(elements_[k - 1]) + " ends");
    element_start_.push_back(arc);
    arc += polyline_length(*line);
    raw.insert(raw.end(), raw.empty() ? line->begin() : line->begin() + 1, line->end());
  }
  pts_ = resample(raw, 0.5);
  const size_t n = pts_.size();
  s_.resize(n);
  for (size_t i = 1; i < n; ++i) s_[i] = s_[i - 1] + distance(pts_[i - 1], pts_[i]);
  inv_spacing_ = n > 1 && s_.back() > 0.0 ? static_cast<double>(n - 1) / s_.back() : 0.0;
  // Element starts in the resampled arc (scale by the length ratio).
  const double scale = arc > 0.0 ? s_.back() / arc : 1.0;
  for (double& e : element_start_) e *= scale;
  heading_.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const Point d = pts_[std::min(i + 1, n - 1)] - pts_[i > 0 ? i - 1 : 0];
    heading_[i] = std::atan2(d.y, d.x);
    if (i > 0) heading_[i] = heading_[i - 1] + wrap_angle(heading_[i] - heading_[i - 1]);
  }
  std::vector<double> k(n, 0.0);
  for (size_t i = 1; i + 1 < n; ++i) k[i] = (heading_[i + 1] - heading_[i - 1]) / std::max(s_[i + 1] - s_[i - 1], 1e-6);
  curvature_.assign(n, 0.0);
  for (size_t i = 0; i < n; ++i) {  // 9-point moving average: resampling noise off
    double sum = 0.0;
    int c = 0;
    for (int j = -4; j <= 4; ++j) {
      const auto q = static_cast<long>(i) + j;
      if (q >= 0 && q < static_cast<long>(n)) sum += k[static_cast<size_t>(q)], ++c;
    }
    curvature_[i] = sum / c;
  }
  blocks_ = bounding_circles(pts_, kBlock);
  spans_ = bounding_circles(pts_, kSpan);
}

std::vector<Path::Circle> Path::bounding_circles(const std::vector<Point>& pts, size_t per) {
  std::vector<Circle> out;
  const size_t n = pts.size();
  for (size_t b = 0; b * per + 1 < n; ++b) {
    Aabb box;
    const size_t last = std::min(n - 1, (b + 1) * per);  // a block of segments holds its end knot
    for (size_t i = b * per; i <= last; ++i) box.add(pts[i]);
    Circle c{{0.5 * (box.x0 + box.x1), 0.5 * (box.y0 + box.y1)}, 0.0};
    for (size_t i = b * per; i <= last; ++i) c.radius = std::max(c.radius, distance(pts[i], c.centre));
    out.push_back(c);
  }
  return out;
}

int Path::segment(double s) const {
  // The last i with s_[i] <= s, clamped to [0, n - 2] (what upper_bound - 1 gives). The
  // knots are nearly 0.5 m apart, so s / spacing lands within a step or two of it.
  const int last = static_cast<int>(s_.size()) - 2;
  if (last <= 0 || std::isnan(s)) return std::max(last, 0);  // as upper_bound: NaN is below no knot
  int i = std::clamp(static_cast<int>(std::clamp(s * inv_spacing_, 0.0, static_cast<double>(last))), 0, last);
  while (i > 0 && s_[static_cast<size_t>(i)] > s) --i;
  while (i < last && s_[static_cast<size_t>(i) + 1] <= s) ++i;
  return i;
}

Pose Path::pose(double s, double lateral) const {
  const int i = segment(s);
  const auto u = static_cast<size_t>(i);
  const double len = s_[u + 1] - s_[u];
  const double t = len > 0.0 ? std::clamp((s - s_[u]) / len, 0.0, 1.0) : 0.0;
  const Point p = pts_[u] + t * (pts_[u + 1] - pts_[u]);
  const double h = heading_[u] + t * (heading_[u + 1] - heading_[u]);
  if (lateral == 0.0) return {p.x, p.y, wrap_angle(h)};  // the centre line: no sin / cos
  return {p.x - lateral * std::sin(h), p.y + lateral * std::cos(h), wrap_angle(h)};
}

double Path::heading(double s) const { return pose(s).heading; }

double Path::curvature(double s) const {
  const int i = segment(s);
  const auto u = static_cast<size_t>(i);
  const double len = s_[u + 1] - s_[u];
  const double t = len > 0.0 ? std::clamp((s - s_[u]) / len, 0.0, 1.0) : 0.0;
  return curvature_[u] + t * (curvature_[u + 1] - curvature_[u]);
}

MapId Path::element_at(double s) const {
  const auto it = std::upper_bound(element_start_.begin(), element_start_.end(), s);
  const size_t k = it == element_start_.begin() ? 0 : static_cast<size_t>(it - element_start_.begin()) - 1;
  return elements_[k];
}

Projection Path::project_near(Point p, double hint, double back, double ahead, double within) const {
  const int i0 = segment(hint - back), i1 = segment(hint + ahead) + 1;
  // Squared distance to segment i, and the projection it gives.
  auto to_segment = [&](int i) {
    const auto u = static_cast<size_t>(i);
    const Point a = pts_[u], ab = pts_[u + 1] - a;
    const double len2 = dot(ab, ab);
    const double t = len2 > 0.0 ? std::clamp(dot(p - a, ab) / len2, 0.0, 1.0) : 0.0;
    const Point q = p - (a + t * ab);
    return Projection{s_[u] + t * std::sqrt(len2), cross(ab, p - a) >= 0.0 ? 1.0 : -1.0, dot(q, q)};
  };
  // Squared distances throughout: one square root for the winner only. Where the caller
  // bounds the distance, start from that bound (a little over it, so a point exactly at
  // it is still found).
  Projection best{0.0, 0.0, within < INFINITY ? within * within * (1.0 + 1e-9) + 1e-12 : INFINITY};
  int best_i = -1;
  // The segment at the hint first: it is usually the nearest or close to it, so the block
  // test below skips most of the window. Ties go to the lower index, so the answer is the
  // first nearest segment in arc order, as a plain scan finds it.
  const int h = std::clamp(segment(hint), i0, std::max(i0, i1 - 1));
  if (h < i1) {
    const Projection ph = to_segment(h);
    if (ph.distance < best.distance) best = ph, best_i = h;
  }
  // Every point of a block's segments lies within its circle: skip the block whole when
  // even the circle is farther than the best (exact: the minimum and the first index
  // reaching it are unchanged; the margin covers rounding).
  auto beyond = [&](const Circle& c) {
    const double lower = distance(p, c.centre) - c.radius;
    return lower > 0.0 && lower * lower > best.distance * (1.0 + 1e-9) + 1e-12;
  };
  for (int i = i0; i < i1; ++i) {
    if (i % kBlock == 0 && best.distance < INFINITY) {
      if (i % kSpan == 0 && beyond(spans_[static_cast<size_t>(i / kSpan)])) {
        i += kSpan - 1;
        continue;
      }
      if (beyond(blocks_[static_cast<size_t>(i / kBlock)])) {
        i += kBlock - 1;
        continue;
      }
    }
    if (i == h) continue;
    const Projection pi = to_segment(i);
    if (pi.distance < best.distance || (pi.distance == best.distance && i < best_i)) best = pi, best_i = i;
  }
  if (best_i < 0) return {0.0, 0.0, INFINITY};  // nothing within the bound
  best.distance = std::sqrt(best.distance);
  best.lateral *= best.distance;
  return best;
}

}  // namespace hoplan::scene
