// The planners by name, for the runner and the command line.
#include <stdexcept>

#include "host/planners/hoplan_planner.h"
#include "host/planners/planners.h"

namespace hoplan::sim {

std::unique_ptr<Planner> make_planner(const std::string& name, const PlannerSettings& settings) {
  if (name != "hoplan" && !settings.options.empty())
    throw std::invalid_argument("planner '" + name + "' takes no --planner-option (got '" + settings.options.front() + "')");
  if (name == "log_replay") return planners::make_log_replay();
  if (name == "idm") return planners::make_idm();
  if (name == "pdm_closed") return planners::make_pdm_closed();
  if (name == "hoplan") return planners::make_hoplan(settings);
  throw std::invalid_argument("unknown planner '" + name + "' (log_replay, idm, pdm_closed, hoplan)");
}

std::vector<std::string> planner_names() { return {"log_replay", "idm", "pdm_closed", "hoplan"}; }

}  // namespace hoplan::sim
