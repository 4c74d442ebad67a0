#include "host/scene/scenario.h"

#include <stdexcept>

namespace hoplan::scene {

const char* category_name(ObjectType t) {
  switch (t) {
    case ObjectType::Vehicle: return "vehicle";
    case ObjectType::Pedestrian: return "pedestrian";
    case ObjectType::Bicycle: return "bicycle";
    case ObjectType::TrafficCone: return "traffic_cone";
    case ObjectType::Barrier: return "barrier";
    case ObjectType::CzoneSign: return "czone_sign";
    case ObjectType::GenericObject: return "generic_object";
    case ObjectType::Ego: return "ego";
  }
  return "generic_object";
}

std::optional<ObjectType> object_type_from_category(const std::string& n) {
  for (int i = 0; i <= 6; ++i)
    if (n == category_name(static_cast<ObjectType>(i))) return static_cast<ObjectType>(i);
  return std::nullopt;
}

const char* light_status_name(LightStatus s) {
  switch (s) {
    case LightStatus::Green: return "green";
    case LightStatus::Yellow: return "yellow";
    case LightStatus::Red: return "red";
    case LightStatus::Unknown: return "unknown";
  }
  return "unknown";
}

std::optional<LightStatus> light_status_from_name(const std::string& s) {
  for (int i = 0; i <= 3; ++i)
    if (s == light_status_name(static_cast<LightStatus>(i))) return static_cast<LightStatus>(i);
  return std::nullopt;
}

const std::vector<std::string>& val14_scenario_types() {
  static const std::vector<std::string> types{
      "starting_left_turn",
      "starting_right_turn",
      "starting_straight_traffic_light_intersection_traversal",
      "stopping_with_lead",
      "high_lateral_acceleration",
      "high_magnitude_speed",
      "low_magnitude_speed",
      "traversing_pickup_dropoff",
      "waiting_for_pedestrian_to_cross",
      "behind_long_vehicle",
      "stationary_in_traffic",
      "near_multiple_vehicles",
      "changing_lane",
      "following_lane_with_lead",
  };
  return types;
}

const Frame& Scenario::before(int iteration, int back) const {
  const int k = iteration - back;
  if (k >= 0) return frames.at(static_cast<size_t>(k));
  const int h = static_cast<int>(history.size()) + k;
  if (h < 0) return history.empty() ? frames.front() : history.front();
  return history[static_cast<size_t>(h)];
}

}  // namespace hoplan::scene
