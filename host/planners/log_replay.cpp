// The log replay planner (nuPlan's LogFuturePlanner): the current state and the
// expert's next 16 poses at 0.5 s from the log. An oracle: it reads the scenario.
#include <stdexcept>

#include "host/planners/planners.h"

namespace hoplan::planners {

namespace {
class LogReplayPlanner : public sim::Planner {
 public:
  std::string name() const override { return "log_replay"; }
  bool is_oracle() const override { return true; }
  void set_scenario(const scene::Scenario* s) override { scenario_ = s; }
  void initialize(const sim::PlannerInitialization&) override {}
  sim::Trajectory compute_trajectory(const sim::PlannerInput& in) override {
    if (!scenario_) throw std::logic_error("log_replay: no scenario");
    std::vector<sim::TrajectoryPoint> pts{{in.time_us, in.ego().rear_axle}};
    const int n = static_cast<int>(scenario_->frames.size());
    for (int k = 1; k <= 16; ++k) {
      const int idx = in.iteration + 5 * k;  // 0.5 s = 10 log rows = 5 iterations
      const scene::Frame* f = idx < n ? &scenario_->frames[static_cast<size_t>(idx)]
                                      : (idx - n < static_cast<int>(scenario_->future.size()) ? &scenario_->future[static_cast<size_t>(idx - n)] : nullptr);
      if (!f) break;
      pts.push_back({f->timestamp_us, f->ego.rear_axle});
    }
    return sim::Trajectory(std::move(pts));
  }

 private:
  const scene::Scenario* scenario_ = nullptr;
};
}  // namespace

std::unique_ptr<sim::Planner> make_log_replay() { return std::make_unique<LogReplayPlanner>(); }

}  // namespace hoplan::planners
