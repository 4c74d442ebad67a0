#pragma once
// Closed- and open-loop simulation of one scenario (docs/simulation.md, Simulator): 0.1 s steps
// on the log's own clock, the 22-sample history buffer, the loop order of
// nuplan/planning/simulation/simulation.py, the planner called every iteration with its
// wall time recorded, and the TwoStageController (CLS) or log playback (OLS).
#include <memory>
#include <string>
#include <vector>

#include "host/scene/map.h"
#include "host/scene/scenario.h"
#include "host/sim/controller.h"
#include "host/sim/planner.h"

namespace hoplan::sim {

enum class Challenge { OpenLoop, ClosedLoopNonReactive, ClosedLoopReactive };
const char* challenge_name(Challenge c);   // open_loop_boxes, closed_loop_nonreactive_agents, ...
const char* challenge_short(Challenge c);  // ols, cls-nr, cls-r
Challenge parse_challenge(const std::string& s);  // ols | cls-nr | cls-r

struct Sample {
  int iteration = 0;
  scene::EgoState ego;
  std::vector<scene::TrackedObject> objects;
  std::vector<scene::TrafficLight> lights;
  Trajectory trajectory;
};

struct SimulationHistory {
  std::vector<Sample> samples;      // one per planner call (iterations 0..N-2)
  std::vector<double> planner_runtimes_s;
  std::vector<PlannerStepReport> step_reports;  // per planner call, where the planner reports stages
  bool failed = false;
  std::string failure;  // why, naming the iteration
  int failed_iteration = -1;
};

// The reactive observation (IDM agents) lives in host/sim/idm_agents.h.
class Observation {
 public:
  virtual ~Observation() = default;
  virtual std::vector<scene::TrackedObject> objects_at(int iteration) = 0;
  // Called after the ego moved from iteration to iteration + 1 (ego still the old state).
  virtual void update(int iteration, const scene::EgoState& ego_before, const std::vector<scene::TrafficLight>& lights) = 0;
};
std::unique_ptr<Observation> make_observation(Challenge c, const scene::Scenario& s, const scene::Map& map);

SimulationHistory simulate(const scene::Scenario& scenario, const scene::Map& map, Planner& planner, Challenge challenge);

// The scenario's initial ego state as the devkit builds it: the log pose at iteration
// 0 as the rear axle, tire steering angle 0.
scene::EgoState initial_ego_state(const scene::Scenario& s);

}  // namespace hoplan::sim
