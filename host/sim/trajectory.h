#pragma once
// A planned trajectory: rear-axle poses with timestamps, interpolated as nuPlan's
// InterpolatedTrajectory does (positions linearly, headings through the unwrapped
// angle), valid only inside [start, end].
#include <cstdint>
#include <vector>

#include "host/scene/geometry.h"

namespace hoplan::sim {

struct TrajectoryPoint {
  std::int64_t time_us = 0;
  scene::Pose rear_axle;
};

class Trajectory {
 public:
  Trajectory() = default;
  // Throws std::invalid_argument if fewer than 2 points, times not increasing, or a
  // pose is not finite.
  explicit Trajectory(std::vector<TrajectoryPoint> points);
  std::int64_t start_us() const { return points_.front().time_us; }
  std::int64_t end_us() const { return points_.back().time_us; }
  bool covers(std::int64_t t_us) const { return !points_.empty() && t_us >= start_us() && t_us <= end_us(); }
  // Throws std::out_of_range outside [start, end].
  scene::Pose at(std::int64_t t_us) const;
  const std::vector<TrajectoryPoint>& points() const { return points_; }
  bool empty() const { return points_.empty(); }

 private:
  std::vector<TrajectoryPoint> points_;
  std::vector<double> unwrapped_;
};

}  // namespace hoplan::sim
