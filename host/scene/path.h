#pragma once
// A smooth arc-length path over a sequence of lanes and lane connectors: baselines
// joined, resampled every 0.5 m, with interpolated heading and smoothed curvature. The
// synthetic world's drivers, the IDM agents and the rule-based planners follow it.
#include <vector>

#include "host/scene/map.h"

namespace hoplan::scene {

// A smooth arc-length path over a sequence of lanes and lane connectors.
class Path {
 public:
  Path() = default;
  Path(const Map& map, std::vector<MapId> elements);
  double length() const { return s_.empty() ? 0.0 : s_.back(); }
  Pose pose(double s, double lateral = 0.0) const;
  double heading(double s) const;
  double curvature(double s) const;
  // The lane / connector at arc length s, and where each element starts.
  MapId element_at(double s) const;
  const std::vector<MapId>& elements() const { return elements_; }
  double element_start(size_t i) const { return element_start_[i]; }
  // Projection of p onto the path near arc s_hint (searching [s_hint - back, s_hint + ahead]):
  // the first nearest point in arc order. A caller that rejects projections farther than
  // `within` may say so: when nothing in the window is that near, the answer is any
  // projection with distance > within (the search stops early), otherwise the same one.
  Projection project_near(Point p, double s_hint, double back, double ahead, double within = INFINITY) const;

 private:
  int segment(double s) const;
  std::vector<MapId> elements_;
  std::vector<double> element_start_;
  std::vector<Point> pts_;
  std::vector<double> s_, heading_, curvature_;
  double inv_spacing_ = 0.0;  // knots per metre of arc, on average (segment's first guess)
  // Bounding circles of blocks of kBlock segments, and of spans of kSpan: project_near
  // skips the spans, then the blocks, that cannot hold a nearer point than the best so far.
  struct Circle {
    Point centre;
    double radius = 0.0;
  };
  static constexpr int kBlock = 4, kSpan = 32;
  static std::vector<Circle> bounding_circles(const std::vector<Point>& pts, size_t per);
  std::vector<Circle> blocks_, spans_;
};

}  // namespace hoplan::scene
