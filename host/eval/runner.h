#pragma once
// Benchmark runs (the evaluation layer, above the simulator, the metrics and the planners):
// scenarios x challenges for one planner, in parallel on one machine
// (one planner instance per worker, maps loaded once and shared read-only), resumable
// (finished scenarios are skipped), sliceable into deterministic shards, every
// scenario's result written as JSON, failures counted and named, and the tables
// aggregated as nuPlan's weighted-average aggregator does.
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "host/nuplan/scenarios.h"
#include "host/sim/simulation.h"

namespace hoplan::eval {

struct RunOptions {
  std::string planner = "log_replay";
  sim::PlannerSettings planner_settings;  // the learned planner's model, weights, device
  std::string label;                 // the planner's name in the run's files and tables (default: planner)
  std::string planner_label() const { return label.empty() ? planner : label; }
  // Every N-th step's picture of a planner that draws (hoplan) under
  // <out>/pictures/<challenge>/<label>/<token>/; 0: none.
  int step_pictures_every = 0;
  std::vector<sim::Challenge> challenges{sim::Challenge::ClosedLoopNonReactive};
  std::string scenarios_dir;
  nuplan::ScenarioFilter filter = nuplan::ScenarioFilter::challenge();
  int workers = 1;
  int shard = 1, shards = 1;  // 1-based K of N
  std::string out_dir;
  // A rerun skips the scenarios whose result file reads back as a whole result (a
  // truncated or foreign file is run again); with retry_failed also those that failed.
  bool retry_failed = false;
  std::function<void(int done, int total)> progress;
};

struct RunSummary {
  int total = 0, skipped = 0, failed = 0, rerun_damaged = 0;  // rerun_damaged: result files that did not read back
  std::vector<std::string> write_errors;  // results that could not be written (each also counted in failed)
  std::vector<std::string> unreadable_logs;  // "path: why" of each log that could not be read (its scenarios not run)
  std::vector<std::string> dropped_scenarios;  // "log: token (type): why" of each left out by the filter's rules
  double wall_s = 0.0, simulated_s = 0.0, planner_s = 0.0, metrics_s = 0.0;
};

// Runs (or resumes) the benchmark; writes <out>/scenarios/<challenge>/<planner>/<token>.json.
// A run holds <out>/.lock-<shard>-of-<shards> while it writes: a second run of the same
// shard into the same directory is refused (other shards may share it: every file is
// written whole, io::write_file_atomic).
RunSummary run_benchmark(const RunOptions& options);

// The scenario slice a shard runs: sorted by (log, token), every N-th from K-1.
std::vector<nuplan::ScenarioRef> shard_slice(std::vector<nuplan::ScenarioRef> refs, int shard, int shards);

// Reads every scenario JSON under the run directories and writes the tables to out_dir:
// <challenge>_<planner>.csv (scenario rows, per-type rows, final row) and summary.md
// (the paper's layout: final score per challenge, then the metric averages per type).
// Returns the summary text.
std::string write_tables(const std::vector<std::string>& run_dirs, const std::string& out_dir);

// A number with a fixed count of decimals, as the tables (and reports) print them.
std::string fixed_decimals(double v, int decimals);

}  // namespace hoplan::eval
