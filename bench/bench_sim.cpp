// The simulator's two-stage controller (host/sim/controller.h): what one step of
// `hoplan simulate` pays to track a plan, and what the planner's tracked check pays to
// roll a plan out through the same controller (a fit once, then a command per step).
// The plan: 8 s at 0.1 s, 10 m/s into a 40 m-radius bend, the ego 0.3 m off it.
#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

#include "host/sim/controller.h"

namespace hoplan::sim {
namespace {

Trajectory bend_plan() {
  std::vector<TrajectoryPoint> pts;
  const double v = 10.0, radius = 40.0;
  for (int k = 0; k <= 80; ++k) {
    const double s = v * 0.1 * k;
    const double straight = 20.0;  // 2 s straight, then the bend
    scene::Pose p;
    if (s <= straight) {
      p = {s, 0.0, 0.0};
    } else {
      const double a = (s - straight) / radius;
      p = {straight + radius * std::sin(a), radius * (1.0 - std::cos(a)), a};
    }
    pts.push_back({static_cast<std::int64_t>(k) * 100'000, p});
  }
  return Trajectory(std::move(pts));
}

scene::EgoState start_state() {
  scene::EgoState e;
  e.rear_axle = {0.0, 0.3, 0.02};
  e.vx = 9.5;
  return e;
}

// One simulator step: fit and track (what lqr_track does at every 0.1 s of a scenario).
void BM_lqr_track(benchmark::State& st) {
  const Trajectory plan = bend_plan();
  const scene::EgoState ego = start_state();
  for (auto _ : st) benchmark::DoNotOptimize(lqr_track(ego, 0, plan));
}
BENCHMARK(BM_lqr_track)->Unit(benchmark::kMicrosecond);

// The fit alone (velocity and curvature profiles over the plan's 8 s).
void BM_fit_reference(benchmark::State& st) {
  const Trajectory plan = bend_plan();
  for (auto _ : st) benchmark::DoNotOptimize(fit_reference(plan));
}
BENCHMARK(BM_fit_reference)->Unit(benchmark::kMicrosecond);

// A command with the fit done once (the rollout's inner step).
void BM_lqr_track_fitted(benchmark::State& st) {
  const Trajectory plan = bend_plan();
  const TrackingReference ref = fit_reference(plan);
  const scene::EgoState ego = start_state();
  for (auto _ : st) benchmark::DoNotOptimize(lqr_track(ego, 0, plan, ref));
}
BENCHMARK(BM_lqr_track_fitted)->Unit(benchmark::kMicrosecond);

// The planner's tracked check: 4 s (40 steps, its 8 knots of 0.5 s) through the controller.
void BM_roll_out(benchmark::State& st) {
  const Trajectory plan = bend_plan();
  const scene::EgoState ego = start_state();
  const int steps = static_cast<int>(st.range(0));
  for (auto _ : st) benchmark::DoNotOptimize(roll_out(ego, plan, steps));
  st.SetItemsProcessed(st.iterations() * steps);
}
BENCHMARK(BM_roll_out)->Arg(40)->Arg(80)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace hoplan::sim

BENCHMARK_MAIN();
