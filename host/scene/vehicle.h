#pragma once
// Vehicle geometry: the one place for it. Poses are rear-axle poses (nuPlan's).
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

}  // namespace hoplan::scene
