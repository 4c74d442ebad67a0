#include "host/sim/simulation.h"

#include <chrono>
#include <stdexcept>

namespace hoplan::sim {

const char* challenge_name(Challenge c) {
  switch (c) {
    case Challenge::OpenLoop: return "open_loop_boxes";
    case Challenge::ClosedLoopNonReactive: return "closed_loop_nonreactive_agents";
    case Challenge::ClosedLoopReactive: return "closed_loop_reactive_agents";
  }
  return "?";
}
const char* challenge_short(Challenge c) {
  switch (c) {
    case Challenge::OpenLoop: return "ols";
    case Challenge::ClosedLoopNonReactive: return "cls-nr";
    case Challenge::ClosedLoopReactive: return "cls-r";
  }
  return "?";
}
Challenge parse_challenge(const std::string& s) {
  if (s == "ols") return Challenge::OpenLoop;
  if (s == "cls-nr") return Challenge::ClosedLoopNonReactive;
  if (s == "cls-r") return Challenge::ClosedLoopReactive;
  throw std::invalid_argument("challenge '" + s + "': expected ols, cls-nr or cls-r");
}

scene::EgoState initial_ego_state(const scene::Scenario& s) {
  scene::EgoState e = s.frames.front().ego;
  e.steering_angle = 0.0;
  e.yaw_acceleration = 0.0;
  return e;
}

namespace {

// Log replay of every tracked object (TracksObservation): never reacts to the ego.
class LogReplayObservation : public Observation {
 public:
  explicit LogReplayObservation(const scene::Scenario& s) : s_(s) {}
  std::vector<scene::TrackedObject> objects_at(int i) override { return s_.at(i).objects; }
  void update(int, const scene::EgoState&, const std::vector<scene::TrafficLight>&) override {}

 private:
  const scene::Scenario& s_;
};

}  // namespace

std::unique_ptr<Observation> make_idm_observation(const scene::Scenario& s, const scene::Map& map);  // idm_agents.cpp

std::unique_ptr<Observation> make_observation(Challenge c, const scene::Scenario& s, const scene::Map& map) {
  if (c == Challenge::ClosedLoopReactive) return make_idm_observation(s, map);
  return std::make_unique<LogReplayObservation>(s);
}

SimulationHistory simulate(const scene::Scenario& scenario, const scene::Map& map, Planner& planner, Challenge challenge) {
  SimulationHistory h;
  const int n = static_cast<int>(scenario.frames.size());
  if (n < 2) throw std::invalid_argument("simulate: scenario " + scenario.token + " has fewer than 2 iterations");
  planner.set_scenario(&scenario);
  planner.initialize({scenario.route_roadblock_ids, scenario.mission_goal, &map});
  auto observation = make_observation(challenge, scenario, map);

  // The history buffer: the 21 log samples before iteration 0, then the current state.
  std::vector<scene::EgoState> egos;
  std::vector<std::vector<scene::TrackedObject>> observations;
  for (const auto& f : scenario.history) egos.push_back(f.ego), observations.push_back(f.objects);
  scene::EgoState ego = initial_ego_state(scenario);
  egos.push_back(ego);
  observations.push_back(observation->objects_at(0));
  constexpr size_t kBuffer = 22;

  for (int i = 0; i + 1 < n; ++i) {
    const std::int64_t now = scenario.at(i).timestamp_us;
    const size_t first = egos.size() > kBuffer ? egos.size() - kBuffer : 0;
    const std::vector<scene::TrafficLight>& lights = scenario.at(i).lights;
    PlannerInput in{i, now, std::span(egos).subspan(first), std::span(observations).subspan(first), lights};
    Trajectory traj;
    const auto t0 = std::chrono::steady_clock::now();
    try {
      traj = planner.compute_trajectory(in);
    } catch (const std::exception& e) {
      h.failed = true, h.failed_iteration = i;
      h.failure = std::string("planner threw at iteration ") + std::to_string(i) + ": " + e.what();
      return h;
    }
    h.planner_runtimes_s.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    if (const PlannerStepReport* r = planner.last_step_report()) h.step_reports.push_back(*r);
    if (traj.empty() || !traj.covers(now) || traj.end_us() < now + 8'000'000 - 1000) {
      h.failed = true, h.failed_iteration = i;
      h.failure = "iteration " + std::to_string(i) + ": the trajectory " +
                  (traj.empty() ? std::string("is empty")
                                : !traj.covers(now) ? "does not cover the current time"
                                                    : "covers only " + std::to_string(static_cast<double>(traj.end_us() - now) * 1e-6) +
                                                          " s (8 s are required)");
      return h;
    }
    h.samples.push_back({i, ego, observations.back(), lights, traj});
    // Advance: ego controller, then the observation (which still sees the old ego).
    const std::int64_t next = scenario.at(i + 1).timestamp_us;
    const scene::EgoState before = ego;
    if (challenge == Challenge::OpenLoop) {
      ego = scenario.at(i + 1).ego;
    } else {
      ego = propagate(ego, lqr_track(ego, now, traj), next);
    }
    observation->update(i, before, lights);
    egos.push_back(ego);
    observations.push_back(observation->objects_at(i + 1));
  }
  return h;
}

}  // namespace hoplan::sim
