// "No allocation per step after warm-up in the planner": every operator new in this binary
// is counted, and each stage of the hoplan planner's step (the step record's names) is
// charged with what it allocated. After two warm-up steps the stages that run the kernels
// (network; collision map: merge, footprints, group convolution, point selection) allocate
// nothing, and the global-frame stage only the plan it returns (as many allocations as a
// copy of that plan makes). What the others still
// allocate is printed and bounded (docs/planner.md lists it: a few point lists that grow,
// Ipopt's own work).
#include <gtest/gtest.h>

#include <iostream>
#include <map>
#include <string>

#include "host/nuplan/map_io.h"
#include "host/nuplan/scenarios.h"
#include "host/planners/hoplan_planner.h"
#include "tests/support/allocation_counter.h"
#include "tests/support/log_history.h"

namespace hoplan::planners {
namespace {

const std::string kMini = HOPLAN_FIXTURES "/nuplan-mini";

struct StepAllocations {
  std::map<std::string, long> per_stage;
  long plan_storage = 0;  // what a copy of the returned plan allocates: the storage it owns
};

// Allocations per stage of one step at iteration k (after steps at k-2, k-1).
StepAllocations allocations_per_stage(HoplanPlanner& planner, const scene::Scenario& s, int k) {
  std::map<std::string, long> per_stage;
  long mark = 0;
  planner.set_stage_observer([&](const char* stage) {
    const long now = test::allocations_so_far();
    per_stage[stage] += now - mark;  // the map's own node is allocated after `now` is read
    mark = test::allocations_so_far();
  });
  for (int warm = k - 2; warm < k; ++warm) {
    const test::LogHistory h(s, warm);
    planner.compute_trajectory(h.input);
  }
  per_stage.clear();
  const test::LogHistory h(s, k);
  mark = test::allocations_so_far();
  const sim::Trajectory plan = planner.compute_trajectory(h.input);
  planner.set_stage_observer({});
  const long before_copy = test::allocations_so_far();
  const sim::Trajectory copy = plan;
  const long plan_storage = test::allocations_so_far() - before_copy;
  static_cast<void>(copy);
  return {per_stage, plan_storage};
}

TEST(PlannerAllocations, KernelStagesAllocateNothingAfterWarmUp) {
  const nuplan::Dataset d = nuplan::open_dataset(kMini);
  const scene::Map map{nuplan::read_map(d.maps_root, "us-nv-las-vegas-strip")};
  const auto refs = nuplan::find_scenarios(d, nuplan::ScenarioFilter::challenge());
  ASSERT_FALSE(refs.empty());
  const nuplan::LogReader log(refs.front().db_path);
  const scene::Scenario s = nuplan::load_scenario(log, refs.front());
  HoplanPlannerConfig c;
  c.random_seed = 7;
  HoplanPlanner planner(c);
  planner.initialize({s.route_roadblock_ids, s.mission_goal, &map});
  for (int k : {20, 60}) {
    const auto [per_stage, plan_storage] = allocations_per_stage(planner, s, k);
    for (const auto& [stage, n] : per_stage) std::cout << "iteration " << k << ": " << stage << " " << n << " allocations\n";
    ASSERT_EQ(per_stage.size(), 6u);
    EXPECT_EQ(per_stage.at("network"), 0) << "iteration " << k;
    EXPECT_EQ(per_stage.at("collision_map"), 0) << "iteration " << k;
    // The scenes reuse their point lists (RasterScene::recycle), the history frames their
    // object lists, and the ego's map query its candidate list: the non-drivable stage
    // allocates nothing, and features only the few lists that grow when the view holds
    // more than the step before. Before the reuse: features 85-313, non_drivable 63-64;
    // 2026-12-24: features 3-10, non_drivable 9-10.
    EXPECT_LE(per_stage.at("features"), 20) << "iteration " << k;
    EXPECT_EQ(per_stage.at("non_drivable"), 0) << "iteration " << k;
    // The global-frame stage allocates the returned plan and nothing else.
    EXPECT_GT(plan_storage, 0);
    EXPECT_EQ(per_stage.at("trajectory"), plan_storage) << "iteration " << k;
  }
}

}  // namespace
}  // namespace hoplan::planners
