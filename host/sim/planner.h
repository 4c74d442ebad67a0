#pragma once
// The planner API, mirroring nuPlan's AbstractPlanner (docs/simulation.md, Simulator): initialize once
// per scenario with the route, the mission goal and the map; compute_trajectory at
// every 0.1 s iteration with the 22-sample history buffer and the traffic lights.
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "host/scene/map.h"
#include "host/scene/scenario.h"
#include "host/sim/trajectory.h"

namespace hoplan::sim {

struct PlannerInitialization {
  std::vector<scene::MapId> route_roadblock_ids;
  std::optional<scene::Pose> mission_goal;
  const scene::Map* map = nullptr;
};

struct PlannerInput {
  int iteration = 0;
  std::int64_t time_us = 0;
  // Oldest to newest; the last is the current state. 22 entries at 0.1 s once full.
  std::span<const scene::EgoState> ego_history;
  std::span<const std::vector<scene::TrackedObject>> observation_history;
  std::span<const scene::TrafficLight> traffic_lights;
  const scene::EgoState& ego() const { return ego_history.back(); }
  const std::vector<scene::TrackedObject>& objects() const { return observation_history.back(); }
};

// What a planner did in its last step, for the step record: each stage's wall time in
// order, and the fallback taken (empty when none).
struct PlannerStepReport {
  std::vector<std::pair<std::string, double>> stage_seconds;
  std::string fallback;
  // Empties every field but keeps their capacity (a planner step then allocates nothing for it).
  void clear() {
    stage_seconds.clear();
    fallback.clear();
  }
};

class Planner {
 public:
  virtual ~Planner() = default;
  virtual std::string name() const = 0;
  virtual void initialize(const PlannerInitialization& init) = 0;
  // Must cover the current time and at least 8 s after it.
  virtual Trajectory compute_trajectory(const PlannerInput& input) = 0;
  // Oracles read the scenario itself (the log); they are marked as such in results.
  virtual bool is_oracle() const { return false; }
  virtual void set_scenario(const scene::Scenario*) {}
  // The last step's stages and fallback; null for planners without stages.
  virtual const PlannerStepReport* last_step_report() const { return nullptr; }
  // Write a picture of every `every`-th step into `dir` (step_<iteration>.png), for planners
  // that have something to draw; every <= 0 stops it.
  virtual void set_step_pictures(const std::string& /*dir*/, int /*every*/) {}
};

// What a learned planner is built from (the rule-based planners ignore it).
struct PlannerSettings {
  std::string model = "hoplan-r18-small";  // network preset
  std::string weights;                     // .safetensors; empty: the model that ships for the preset
  std::string backend = "cpu";             // cpu | gl (the GLSL kernels in the GL context)
  // KEY=VALUE tuning overrides, applied in order (hoplan: the post-solver's weights, S_o,
  // S_h, ...; see planners::apply_planner_option). A planner without options refuses any.
  std::vector<std::string> options;
};


}  // namespace hoplan::sim
