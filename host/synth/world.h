#pragma once
// The synthetic world's dynamics: vehicles on lane paths driven by IDM (with stop
// targets for red lights, pedestrians and scripted stops), scripted pedestrians,
// static objects, traffic-light phases, and the expert ego driver, stepped jointly at
// the log's 20 Hz. The expert has privileged knowledge: it sees where every
// pedestrian will be over the next seconds and the light schedule ahead, and drives
// jerk-limited within nuPlan's comfort bounds at or below the speed limit.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "host/scene/map.h"
#include "host/scene/path.h"
#include "host/scene/scenario.h"

namespace hoplan::synth {

using scene::Path;

struct VehicleSpec {
  std::string token;  // track token (16 hex characters); names the vehicle in messages
  bool is_ego = false;
  scene::ObjectType type = scene::ObjectType::Vehicle;
  double length = 4.8, width = 2.0, height = 1.6;
  std::vector<scene::MapId> route;  // lanes and connectors
  double s0 = 0.0, v0 = 0.0;        // initial arc (of the reference point) and speed
  double desired_speed = 10.0;      // cruise speed (capped by limits)
  // Scripted behaviour.
  std::optional<double> stop_at;       // stop the front bumper at this arc length
  std::optional<double> stop_until_t;  // ... and hold until this time (then go)
  double lane_change_start = -1.0;     // time (s) a lane change begins, < 0: none
  double lane_change_duration = 4.5;
  double initial_lateral = 0.0;  // offset from the route's lane at t=0 (the lane it leaves)
  double headway = 1.2;          // IDM time gap
  double min_gap = 2.0;          // IDM standstill gap, bumper to bumper
  bool obeys_lights = true;
};

struct PedestrianSpec {
  std::string token;
  // Piecewise-linear walk: times (s) and positions, held before the first and after the last.
  std::vector<double> times;
  std::vector<scene::Point> points;
};

struct StaticSpec {
  std::string token;
  scene::ObjectType type = scene::ObjectType::Vehicle;
  scene::Pose pose;  // centre
  double length = 4.6, width = 1.9, height = 1.5;
};

// Green intervals per lane connector; every signalised connector not green is red.
struct LightPhase {
  double t0 = 0.0, t1 = 0.0;
  std::vector<scene::MapId> green;
};

struct WorldSpec {
  std::vector<VehicleSpec> vehicles;  // exactly one has is_ego
  std::vector<PedestrianSpec> pedestrians;
  std::vector<StaticSpec> statics;
  std::vector<LightPhase> phases;
  double duration_s = 40.0;
};

struct SimulatedWorld {
  std::vector<scene::Frame> frames;  // 20 Hz, timestamps in µs from 0; frame tokens empty
};

inline constexpr double kLogDt = 0.05;  // nuPlan's lidar_pc rate

// Steps the world; throws std::invalid_argument naming the vehicle if a route is broken.
SimulatedWorld simulate(const scene::Map& map, const WorldSpec& spec);

scene::LightStatus light_at(const WorldSpec& spec, scene::MapId connector, double t);

}  // namespace hoplan::synth
