#pragma once
// The time half of the scene model: ego states, tracked objects and traffic lights per
// frame, and a scenario (nuPlan's 15 s window) with its history, route and goal.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "host/scene/geometry.h"
#include "host/scene/map.h"

namespace hoplan::scene {

// nuPlan's TrackedObjectType values.
enum class ObjectType : int {
  Vehicle = 0,
  Pedestrian = 1,
  Bicycle = 2,
  TrafficCone = 3,
  Barrier = 4,
  CzoneSign = 5,
  GenericObject = 6,
  Ego = 7,
};
const char* category_name(ObjectType t);  // the `category.name` of the log
std::optional<ObjectType> object_type_from_category(const std::string& name);
inline bool is_agent(ObjectType t) {
  return t == ObjectType::Vehicle || t == ObjectType::Pedestrian || t == ObjectType::Bicycle;
}

struct EgoState {
  std::int64_t timestamp_us = 0;
  Pose rear_axle;
  double vx = 0.0, vy = 0.0;  // rear-axle velocity, ego frame
  double ax = 0.0, ay = 0.0;  // rear-axle acceleration, ego frame
  double yaw_rate = 0.0;
  double yaw_acceleration = 0.0;  // simulated states; 0 for log states
  double steering_angle = 0.0;    // tire steering angle; 0 for log states (as the devkit builds them)
  double speed() const { return std::hypot(vx, vy); }
};

struct TrackedObject {
  std::string track_token;  // 16 hex characters
  ObjectType type = ObjectType::Vehicle;
  Pose center;  // geometric centre, heading
  double length = 0.0, width = 0.0, height = 0.0;
  double vx = 0.0, vy = 0.0;  // global frame
  double speed() const { return std::hypot(vx, vy); }
  std::array<Point, 4> corners() const { return box_corners(center, length, width); }
};

enum class LightStatus : int { Green = 0, Yellow = 1, Red = 2, Unknown = 3 };
const char* light_status_name(LightStatus s);  // 'green', 'yellow', 'red', 'unknown'
std::optional<LightStatus> light_status_from_name(const std::string& s);

struct TrafficLight {
  MapId lane_connector_id = 0;
  LightStatus status = LightStatus::Unknown;
};

struct Frame {
  std::int64_t timestamp_us = 0;
  std::string token;  // lidar_pc token, 16 hex characters
  EgoState ego;
  std::vector<TrackedObject> objects;
  std::vector<TrafficLight> lights;
};

// The 14 challenge / Val14 scenario types, in the reference's order.
const std::vector<std::string>& val14_scenario_types();

struct Scenario {
  std::string token;  // the tagged lidar_pc (not iteration 0, which is 3 s earlier)
  std::string type;
  std::string log_name;
  std::string map_location;  // map name, e.g. us-nv-las-vegas-strip
  std::vector<Frame> history;  // the 21 samples before iteration 0, 0.1 s apart, oldest first
  std::vector<Frame> frames;   // iterations 0..N-1 at 0.1 s (~151)
  std::vector<Frame> future;   // log samples after the last iteration (expert beyond the window)
  std::vector<MapId> route_roadblock_ids;
  std::optional<Pose> mission_goal;
  // The frame at iteration k's with its 21 predecessors (history first), for features.
  const Frame& at(int iteration) const { return frames.at(static_cast<size_t>(iteration)); }
  // The sample `back` steps (0.1 s each) before iteration k, reaching into the history.
  const Frame& before(int iteration, int back) const;
};

}  // namespace hoplan::scene
