// The planners by name, for the runner and the command line.
#include <stdexcept>

#include "host/planners/hoplan_planner.h"
#include "host/planners/nn_copy.h"
#include "host/planners/planners.h"
#include "host/planners/registry.h"

namespace hoplan::planners {

std::unique_ptr<sim::Planner> make_planner(const std::string& name, const sim::PlannerSettings& settings) {
  if (name != "hoplan" && name != "nn_copy" && !settings.options.empty())
    throw std::invalid_argument("planner '" + name + "' takes no --planner-option (got '" + settings.options.front() + "')");
  if (name == "log_replay") return make_log_replay();
  if (name == "idm") return make_idm();
  if (name == "idm_lane") return make_idm_lane();
  if (name == "pdm_closed") return make_pdm_closed();
  if (name == "hoplan") return make_hoplan(settings);
  if (name == "nn_copy") return make_nn_copy(nn_copy_config(settings.options));
  throw std::invalid_argument("unknown planner '" + name + "' (log_replay, idm, idm_lane, pdm_closed, hoplan, nn_copy)");
}

std::vector<std::string> planner_names() { return {"log_replay", "idm", "idm_lane", "pdm_closed", "hoplan", "nn_copy"}; }

}  // namespace hoplan::planners
