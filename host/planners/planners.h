#pragma once
// The baseline planners: log replay (the expert, an oracle), nuPlan's IDM planner, and a
// PDM-Closed-style planner (the rule-based anchor).
#include <memory>

#include "host/sim/planner.h"

namespace hoplan::planners {

std::unique_ptr<sim::Planner> make_log_replay();
std::unique_ptr<sim::Planner> make_idm();       // the devkit's IDMPlanner, ported
std::unique_ptr<sim::Planner> make_idm_lane();  // hoplan's earlier IDM planner (for comparison)
std::unique_ptr<sim::Planner> make_pdm_closed();

}  // namespace hoplan::planners
