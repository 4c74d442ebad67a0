#include "host/synth/expert_check.h"

#include <cmath>
#include <sstream>

#include "host/scene/vehicle.h"

namespace hoplan::synth {

std::string ExpertReport::summary() const {
  std::ostringstream o;
  o << "collisions " << collisions << ", corner off drivable " << max_corner_outside << " m, overspeed " << max_overspeed
    << " m/s, a_lon [" << min_lon_accel << ", " << max_lon_accel << "], |a_lat| " << max_abs_lat_accel << ", |j_lon| "
    << max_abs_lon_jerk << ", |yaw rate| " << max_abs_yaw_rate << ", |yaw accel| " << max_abs_yaw_accel;
  return o.str();
}

bool ego_touches(const scene::Frame& f) {
  const auto box = scene::footprint(f.ego.rear_axle);
  for (const auto& o : f.objects)
    if (scene::boxes_overlap(box, o.corners())) return true;
  return false;
}

ExpertReport check_expert(const scene::Map& map, const std::vector<scene::Frame>& frames) {
  ExpertReport r;
  const size_t n = frames.size();
  std::vector<double> t(n), heading(n);
  for (size_t i = 0; i < n; ++i) {
    const auto& f = frames[i];
    const scene::Pose& p = f.ego.rear_axle;
    t[i] = static_cast<double>(f.timestamp_us - frames[0].timestamp_us) * 1e-6;
    heading[i] = i == 0 ? p.heading : heading[i - 1] + scene::wrap_angle(p.heading - heading[i - 1]);
    const auto box = scene::footprint(p);
    if (ego_touches(f)) ++r.collisions;
    for (const scene::Point& q : box) r.max_corner_outside = std::max(r.max_corner_outside, map.distance_to_drivable_area(q, 10.0));
    std::optional<double> limit;
    if (const scene::Lane* l = map.lane_at(p.point())) limit = l->speed_limit;
    for (const auto& ref : map.objects_at(p.point(), scene::Layer::LaneConnector)) {
      const auto& lc = map.data().lane_connectors[static_cast<size_t>(ref.index)];
      if (lc.speed_limit) limit = limit ? std::max(*limit, *lc.speed_limit) : *lc.speed_limit;
    }
    if (limit) r.max_overspeed = std::max(r.max_overspeed, f.ego.speed() - *limit);
    r.min_lon_accel = std::min(r.min_lon_accel, f.ego.ax);
    r.max_lon_accel = std::max(r.max_lon_accel, f.ego.ax);
    r.max_abs_lat_accel = std::max(r.max_abs_lat_accel, std::abs(f.ego.ay));
  }
  std::vector<double> yaw_rate(n, 0.0);
  for (size_t i = 1; i + 1 < n; ++i) {
    const double dt = t[i + 1] - t[i - 1];
    r.max_abs_lon_jerk = std::max(r.max_abs_lon_jerk, std::abs(frames[i + 1].ego.ax - frames[i - 1].ego.ax) / dt);
    yaw_rate[i] = (heading[i + 1] - heading[i - 1]) / dt;
    r.max_abs_yaw_rate = std::max(r.max_abs_yaw_rate, std::abs(yaw_rate[i]));
  }
  for (size_t i = 2; i + 2 < n; ++i)
    r.max_abs_yaw_accel = std::max(r.max_abs_yaw_accel, std::abs(yaw_rate[i + 1] - yaw_rate[i - 1]) / (t[i + 1] - t[i - 1]));
  return r;
}

}  // namespace hoplan::synth
