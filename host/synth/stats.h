#pragma once
// What a generated suite holds, measured: per town its size and junction mix, per
// scenario window the agents in the ego's 112 m raster by class, the expert's speed,
// acceleration, jerk and lateral acceleration, and the decisions it made.
#include <array>
#include <string>
#include <vector>

#include "host/scene/scenario.h"
#include "host/synth/town.h"
#include "host/synth/world.h"

namespace hoplan::synth {

struct TownStats {
  std::string location;
  double extent_km2 = 0.0, drivable_km2 = 0.0, lane_km = 0.0;
  int junctions = 0, t_junctions = 0, four_way = 0;
  std::array<int, 4> by_control{};  // Control order
  int roads = 0, one_way = 0, max_lanes = 0, parking_slots = 0, pudo = 0, crosswalks = 0;
};
TownStats measure_town(const Town& town);

// Agent classes counted in the raster.
enum AgentClass : int { kMovingVehicle = 0, kStoppedVehicle, kPedestrian, kBicycle, kStaticObject, kClasses };

struct LogStats {
  std::string type, town;
  double tag_s = 0.0;
  int draws = 0;
  SimulatedWorld::Decisions decisions;
  int agent_contacts = 0;
  std::vector<std::array<int, kClasses>> in_view;  // per 10 Hz frame of the 15 s window
  std::vector<double> speed, accel, jerk, lat_accel;  // the expert over the window (10 Hz)
  bool calm = false;    // |a| never above 0.1 m/s^2
  bool parked = false;  // never faster than 0.3 m/s
};
// The scenario window is the 15 s from 3 s before the tag, as the devkit cuts it.
LogStats measure_log(const std::vector<scene::Frame>& frames_20hz, int tag, const std::string& type);

std::string format_stats(const std::vector<TownStats>& towns, const std::vector<LogStats>& logs);

}  // namespace hoplan::synth
