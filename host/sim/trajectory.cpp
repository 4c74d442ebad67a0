#include "host/sim/trajectory.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace hoplan::sim {

Trajectory::Trajectory(std::vector<TrajectoryPoint> points) : points_(std::move(points)) {
  if (points_.size() < 2) throw std::invalid_argument("trajectory: needs at least 2 states, got " + std::to_string(points_.size()));
  unwrapped_.resize(points_.size());
  for (size_t i = 0; i < points_.size(); ++i) {
    const auto& p = points_[i];
    if (!std::isfinite(p.rear_axle.x) || !std::isfinite(p.rear_axle.y) || !std::isfinite(p.rear_axle.heading))
      throw std::invalid_argument("trajectory: state " + std::to_string(i) + " is not finite (NaN or infinite pose)");
    if (i > 0 && p.time_us <= points_[i - 1].time_us)
      throw std::invalid_argument("trajectory: timestamps must increase (state " + std::to_string(i) + ")");
    unwrapped_[i] = i == 0 ? p.rear_axle.heading : unwrapped_[i - 1] + scene::wrap_angle(p.rear_axle.heading - unwrapped_[i - 1]);
  }
}

scene::Pose Trajectory::at(std::int64_t t) const {
  if (!covers(t))
    throw std::out_of_range("trajectory: time " + std::to_string(t) + " us is outside [" + std::to_string(start_us()) + ", " +
                            std::to_string(end_us()) + "]");
  const auto it = std::upper_bound(points_.begin(), points_.end(), t, [](std::int64_t v, const TrajectoryPoint& p) { return v < p.time_us; });
  const size_t i1 = std::min(static_cast<size_t>(it - points_.begin()), points_.size() - 1);
  const size_t i0 = i1 == 0 ? 0 : i1 - 1;
  const auto& a = points_[i0];
  const auto& b = points_[i1];
  const double u = b.time_us == a.time_us ? 0.0 : static_cast<double>(t - a.time_us) / static_cast<double>(b.time_us - a.time_us);
  return {a.rear_axle.x + u * (b.rear_axle.x - a.rear_axle.x), a.rear_axle.y + u * (b.rear_axle.y - a.rear_axle.y),
          scene::wrap_angle(unwrapped_[i0] + u * (unwrapped_[i1] - unwrapped_[i0]))};
}

}  // namespace hoplan::sim
