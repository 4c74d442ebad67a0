#pragma once
// What makes an expert log good: no contact with any object, every ego corner on the
// drivable area, speed at or below the limit of the lane it is in, and the comfort
// signals inside nuPlan's bounds. Signals come from the ego states at the log's own
// rate, differentiated by central differences (no smoothing: stricter than nuPlan's
// Savitzky-Golay filtered metrics).
#include <string>
#include <vector>

#include "host/scene/map.h"
#include "host/scene/scenario.h"

namespace hoplan::synth {

struct ExpertReport {
  int collisions = 0;                 // frames where the ego box overlaps another box
  double max_corner_outside = 0.0;    // metres a corner lies off the drivable area
  double max_overspeed = 0.0;         // m/s above the lane's limit
  double min_lon_accel = 0.0, max_lon_accel = 0.0;
  double max_abs_lat_accel = 0.0;
  double max_abs_lon_jerk = 0.0;
  double max_abs_yaw_rate = 0.0;
  double max_abs_yaw_accel = 0.0;
  // nuPlan's comfort bounds: -4.05 < a_lon < 2.40, |a_lat| < 4.89, |j_lon| < 4.13,
  // |yaw rate| < 0.95, |yaw accel| < 1.93.
  bool comfortable() const {
    return min_lon_accel > -4.05 && max_lon_accel < 2.40 && max_abs_lat_accel < 4.89 && max_abs_lon_jerk < 4.13 &&
           max_abs_yaw_rate < 0.95 && max_abs_yaw_accel < 1.93;
  }
  bool clean() const { return collisions == 0 && max_corner_outside <= 0.3 && max_overspeed <= 0.01 && comfortable(); }
  std::string summary() const;
};

ExpertReport check_expert(const scene::Map& map, const std::vector<scene::Frame>& frames);

// Whether the ego's box overlaps another object's in this frame.
bool ego_touches(const scene::Frame& frame);

}  // namespace hoplan::synth
