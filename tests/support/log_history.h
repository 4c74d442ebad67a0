#pragma once
// The log's history buffer at iteration k of a scenario, as the simulator hands it to a
// planner in open loop (the 22 most recent samples, oldest first), for planner tests.
#include <vector>

#include "host/scene/scenario.h"
#include "host/sim/planner.h"

namespace hoplan::test {

struct LogHistory {
  std::vector<scene::EgoState> egos;
  std::vector<std::vector<scene::TrackedObject>> objects;
  sim::PlannerInput input;
  LogHistory(const scene::Scenario& s, int k) {
    for (int back = 21; back >= 0; --back) {
      if (k - back < -static_cast<int>(s.history.size())) continue;
      egos.push_back(s.before(k, back).ego);
      objects.push_back(s.before(k, back).objects);
    }
    input = {k, s.at(k).timestamp_us, egos, objects, s.at(k).lights};
  }
};

}  // namespace hoplan::test
