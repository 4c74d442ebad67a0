#pragma once
// The planners hoplan ships, by name, for the runner, the command line and Python:
// log_replay (oracle), idm (nuplan-devkit's, ported), idm_lane (hoplan's own IDM),
// pdm_closed (PDM-Closed-style), hoplan, nn_copy (the nearest training frame's expert).
#include <memory>
#include <string>
#include <vector>

#include "host/sim/planner.h"

namespace hoplan::planners {

std::unique_ptr<sim::Planner> make_planner(const std::string& name, const sim::PlannerSettings& settings = {});
std::vector<std::string> planner_names();

}  // namespace hoplan::planners
