#pragma once
// Vehicle geometry: the one place for it. Poses are rear-axle poses (nuPlan's).
#include <array>

#include "host/scene/geometry.h"

namespace hoplan::scene {

struct VehicleParameters {
  double front_length;  // rear axle -> front bumper, metres
  double rear_length;   // rear axle -> rear bumper
  double width;
  double wheel_base;
  double length() const { return front_length + rear_length; }
  // Offset of the geometric centre ahead of the rear axle.
  double center_offset() const { return 0.5 * (front_length - rear_length); }
};

// nuPlan's Chrysler Pacifica (get_pacifica_parameters).
inline constexpr VehicleParameters kPacifica{4.049, 1.127, 2.297, 3.089};

// The geometric centre of a vehicle at a rear-axle pose, and the pose there.
inline Point center_of(const Pose& rear_axle, const VehicleParameters& v = kPacifica) {
  return to_global(rear_axle, {v.center_offset(), 0.0});
}
// The middle of the front bumper at a rear-axle pose.
inline Point front_of(const Pose& rear_axle, const VehicleParameters& v = kPacifica) {
  return to_global(rear_axle, {v.front_length, 0.0});
}
inline Pose center_pose(const Pose& rear_axle, const VehicleParameters& v = kPacifica) {
  const Point c = center_of(rear_axle, v);
  return {c.x, c.y, rear_axle.heading};
}
// The rear-axle pose of a vehicle whose geometric centre is at `center` (center_pose's inverse).
inline Pose rear_axle_pose(const Pose& center, const VehicleParameters& v = kPacifica) {
  const Point r = to_global(center, {-v.center_offset(), 0.0});
  return {r.x, r.y, center.heading};
}
// Its footprint corners in nuPlan's order: front-left, rear-left, rear-right, front-right.
inline std::array<Point, 4> footprint(const Pose& rear_axle, const VehicleParameters& v = kPacifica) {
  return box_corners(center_pose(rear_axle, v), v.length(), v.width);
}
// The footprint grown `front` metres ahead and `side` metres each side (the planner's
// checks against other objects keep this margin).
inline std::array<Point, 4> grown_footprint(const Pose& rear_axle, double front, double side, const VehicleParameters& v = kPacifica) {
  const Point c = to_global(rear_axle, {0.5 * (v.front_length + front - v.rear_length), 0.0});
  return box_corners({c.x, c.y, rear_axle.heading}, v.length() + front, v.width + 2.0 * side);
}

}  // namespace hoplan::scene
