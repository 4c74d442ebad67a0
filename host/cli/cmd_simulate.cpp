// hoplan simulate: a planner over a scenario set in OLS / CLS-NR / CLS-R, scored as nuPlan.
#include <algorithm>
#include <charconv>
#include <iostream>
#include <sstream>

#include "host/planners/registry.h"
#include "host/cli/commands.h"
#include "host/cli/progress.h"
#include "host/eval/runner.h"

namespace hoplan::cli {
namespace {

struct SimulateArgs {
  std::string planner = "log_replay", challenge = "cls-nr", scenarios, out, shard = "1/1", label;
  sim::PlannerSettings settings;
  std::vector<std::string> types, tokens, logs;
  int workers = 1;
  int per_type = 0;
  int step_pictures = 0;
  bool all_tags = false;
  bool retry_failed = false;
};

void run_simulate(const SimulateArgs& a) {
  eval::RunOptions o;
  o.planner = a.planner;
  o.planner_settings = a.settings;
  o.label = a.label;
  o.step_pictures_every = a.step_pictures;
  o.retry_failed = a.retry_failed;
  {
    const auto names = planners::planner_names();
    if (std::find(names.begin(), names.end(), a.planner) == names.end()) planners::make_planner(a.planner);  // unknown: fails naming them
  }
  if (a.challenge == "all") o.challenges = {sim::Challenge::OpenLoop, sim::Challenge::ClosedLoopNonReactive, sim::Challenge::ClosedLoopReactive};
  else o.challenges = {sim::parse_challenge(a.challenge)};
  o.scenarios_dir = a.scenarios;
  o.filter = a.all_tags ? nuplan::ScenarioFilter{} : nuplan::ScenarioFilter::challenge();
  if (!a.types.empty()) o.filter.types = a.types;
  o.filter.tokens = a.tokens;
  o.filter.log_names = a.logs;
  if (a.per_type > 0) o.filter.num_scenarios_per_type = a.per_type;
  o.workers = a.workers;
  o.out_dir = a.out;
  {
    // K/N exactly: two whole numbers, nothing else ("1/2/3" and "1x/2" are refused).
    const auto slash = a.shard.find('/');
    auto whole = [](std::string_view t, int& out) {
      const auto r = std::from_chars(t.data(), t.data() + t.size(), out);
      return !t.empty() && r.ec == std::errc() && r.ptr == t.data() + t.size();
    };
    const std::string_view text(a.shard);
    if (slash == std::string::npos || !whole(text.substr(0, slash), o.shard) || !whole(text.substr(slash + 1), o.shards) ||
        o.shards < 1 || o.shard < 1 || o.shard > o.shards)
      throw std::invalid_argument("--shard '" + a.shard + "': expected K/N with 1 <= K <= N, e.g. 3/8");
  }
  ProgressBar bar("scenario runs");
  o.progress = [&](int d, int t) { bar.update(d, t); };
  const eval::RunSummary s = eval::run_benchmark(o);
  for (const auto& e : s.write_errors) std::cerr << "not written: " << e << "\n";
  for (const auto& e : s.dropped_scenarios) std::cerr << "scenario " << e << "\n";
  if (!s.dropped_scenarios.empty())
    std::cerr << s.dropped_scenarios.size() << " scenario(s) of the selected types dropped by the scenario filter's rules (named above)\n";
  for (const auto& e : s.unreadable_logs) std::cerr << "log skipped: " << e << "\n";
  if (!s.unreadable_logs.empty()) std::cerr << s.unreadable_logs.size() << " log(s) could not be read; their scenarios were not run\n";
  std::cout << s.total << " scenario runs (" << s.skipped << " already done, skipped; " << (s.rerun_damaged ? std::to_string(s.rerun_damaged) + " damaged results run again; " : std::string()) << s.failed << " failed) in " << s.wall_s << " s wall, "
            << a.workers << " workers\n";
  if (s.wall_s > 0.0 && s.simulated_s > 0.0)
    std::cout << "  " << s.simulated_s << " s simulated: " << s.simulated_s / s.wall_s / std::max(1, a.workers)
              << "x real time per worker; planner " << s.planner_s << " s, metrics " << s.metrics_s << " s\n";
  std::cout << eval::write_tables({a.out}, a.out) << "tables: " << a.out << "/summary.md and " << a.out << "/<challenge>_<planner>.csv\n";
  if (s.failed > 0 || !s.unreadable_logs.empty())
    throw PartialFailure(std::to_string(s.failed) + " of " + std::to_string(s.total) + " scenario runs failed" +
                         (s.unreadable_logs.empty() ? std::string() : ", " + std::to_string(s.unreadable_logs.size()) + " log(s) unreadable") +
                         " (named above and in summary.md; counted as 0): exit code 2");
}

}  // namespace

void add_simulate(CLI::App& app) {
  auto* cmd = app.add_subcommand("simulate", "Simulate a planner on nuPlan-format scenarios and score it as nuPlan does");
  auto a = std::make_shared<SimulateArgs>();
  cmd->add_option("--planner", a->planner, "log_replay (oracle) | idm (the devkit's, ported) | idm_lane (hoplan's own) | pdm_closed | hoplan | "
                  "nn_copy (the nearest training frame's expert; --planner-option cache=TRAIN.cache)");
  cmd->add_option("--model", a->settings.model, "hoplan: network preset (hoplan-r18-small | hoplan-r50)")->capture_default_str();
  cmd->add_option("--weights", a->settings.weights, "hoplan: weights .safetensors (default: the model that ships, models/<preset>.safetensors)");
  auto* backend = cmd->add_option("--backend", a->settings.backend, "hoplan: cpu | gl (the GLSL kernels in the GL context)")->capture_default_str();
  // The spelling of the same choice: cpu, or gpu for the GLSL kernels.
  cmd->add_option_function<std::string>(
         "--device", [a](const std::string& d) { a->settings.backend = d == "gpu" ? "gl" : d; },
         "hoplan: cpu | gpu (the same as --backend cpu | gl)")
      ->check(CLI::IsMember({"cpu", "gpu"}))
      ->excludes(backend);
  cmd->add_option("--planner-option", a->settings.options,
                  "hoplan: KEY=VALUE overrides of the post-solver and collision map (e.g. heatmap=6 sigma_heatmap=1); "
                  "nn_copy: cache=PATH, stride=K; repeatable");
  cmd->add_option("--step-pictures", a->step_pictures, "hoplan: a picture of every N-th step (heatmap, collision map, tau^, plan), for the report")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--label", a->label, "The planner's name in the run's files and tables (default: --planner), e.g. hoplan-no-heatmap");
  cmd->add_option("--challenge", a->challenge, "ols | cls-nr | cls-r | all");
  cmd->add_option("--scenarios", a->scenarios, "Dataset directory (maps/ and data/)")->required();
  cmd->add_option("--out", a->out, "Run directory (re-running skips finished scenarios)")->required();
  cmd->add_option("--types", a->types, "Scenario types")->delimiter(',');
  cmd->add_option("--tokens", a->tokens, "Scenario tokens")->delimiter(',');
  cmd->add_option("--logs", a->logs, "Log names")->delimiter(',');
  cmd->add_option("--per-type", a->per_type, "At most N scenarios per type (equisampled)")->check(CLI::Range(1, 1000000));
  cmd->add_flag("--all-tags", a->all_tags, "Every tagged type, not only the 14 challenge types");
  cmd->add_flag("--retry-failed", a->retry_failed, "Run again the scenarios that failed in an earlier run into --out");
  cmd->add_option("--workers", a->workers, "Parallel workers (one planner each)")->check(CLI::Range(1, 1024));
  cmd->add_option("--shard", a->shard, "Run the K-th of N deterministic slices (K/N)");
  cmd->callback([a] { run_simulate(*a); });
}

}  // namespace hoplan::cli
