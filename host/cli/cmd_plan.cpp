// hoplan plan: one step of the hoplan planner on a logged frame (the log's own history),
// with its stages' times, tau^ beside the post-solver's plan and the expert, and the
// paper-style picture of the step.
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "host/cli/commands.h"
#include "host/features/training_sample.h"
#include "host/nuplan/map_io.h"
#include "host/nuplan/scenarios.h"
#include "host/planners/hoplan_planner.h"

namespace hoplan::cli {
namespace {

struct PlanArgs {
  sim::PlannerSettings settings;
  std::string dataset, scenario, out = "hoplan-plan";
  int iteration = 0;
  int random_seed = -1;
};

void run_plan(const PlanArgs& a) {
  const nuplan::Dataset d = nuplan::open_dataset(a.dataset);
  const scene::Scenario s = nuplan::load_scenario_by_token(d, a.dataset, a.scenario);
  if (a.iteration < 0 || a.iteration + 1 >= static_cast<int>(s.frames.size()))
    throw std::invalid_argument("--iteration must lie in [0, " + std::to_string(s.frames.size() - 1) + ")");
  const scene::Map map(nuplan::read_map(d.maps_root, s.map_location));

  planners::HoplanPlannerConfig config;
  config.settings = a.settings;
  for (const auto& o : a.settings.options) planners::apply_planner_option(config, o);
  if (a.random_seed >= 0) config.random_seed = static_cast<std::uint32_t>(a.random_seed);
  planners::HoplanPlanner planner(config);
  planner.initialize({s.route_roadblock_ids, s.mission_goal, &map});
  // The log's history buffer at the iteration: up to 22 samples, 0.1 s apart.
  std::vector<scene::EgoState> egos;
  std::vector<std::vector<scene::TrackedObject>> objects;
  for (int back = 21; back >= 0; --back) {
    if (a.iteration - back < -static_cast<int>(s.history.size())) continue;
    const scene::Frame& fr = s.before(a.iteration, back);
    egos.push_back(fr.ego);
    objects.push_back(fr.objects);
  }
  const scene::Frame& now = s.at(a.iteration);
  const sim::PlannerInput in{a.iteration, now.timestamp_us, egos, objects, now.lights};
  planner.keep_maps_on_host(true);  // the table below reads the step's maps
  planner.compute_trajectory(in);  // once to allocate, then the timed step
  const sim::Trajectory plan = planner.compute_trajectory(in);
  const auto& step = planner.last_step();

  std::cout << "scenario " << s.token << " (" << s.type << ") iteration " << a.iteration << ", speed " << now.ego.speed() << " m/s\n";
  double total = 0;
  for (const auto& [name, sec] : planner.last_step_report()->stage_seconds) {
    std::printf("  %-14s %8.2f ms\n", name.c_str(), sec * 1e3);
    total += sec;
  }
  std::printf("  %-14s %8.2f ms\n", "step", total * 1e3);
  std::cout << "post-solver: " << solver::to_string(step.result.status) << " in " << step.result.iterations << " iterations ("
            << step.result.message << ")";
  if (!planner.last_step_report()->fallback.empty()) std::cout << "; fallback: " << planner.last_step_report()->fallback;
  std::cout << "\n";
  const std::vector<scene::Pose> expert = features::has_training_future(s, a.iteration) ? features::expert_future(s, a.iteration) : std::vector<scene::Pose>{};
  // Per knot: the plan's footprint over O_nd at its own pose (what the planner checks) and
  // O^ at its pixel (the solver's map, built with tau^'s headings).
  const auto& grid = planner.config().collision.grid;
  const auto own = collision::footprint_overlap(step.map, grid, step.result.trajectory.states);
  const auto map_o = collision::collision_density(step.map, grid, step.result.trajectory.states);
  std::printf("  time    tau^ (x, y)        plan (x, y, v)           overlap  O^     heatmap peak     expert (x, y)\n");
  for (int t = 0; t < static_cast<int>(step.tau.size()); ++t) {
    const auto& q = step.tau[static_cast<std::size_t>(t)];
    const auto& z = step.result.trajectory.states[static_cast<std::size_t>(t + 1)];
    const std::size_t k = static_cast<std::size_t>(t);
    std::printf("  %4.1f s (%7.2f, %6.2f)   (%7.2f, %6.2f, %5.2f)   %5.2f  %5.2f", 0.5 * (t + 1), q.x, q.y, z.x, z.y, z.speed,
                k < own.size() ? own[k] : NAN, k < map_o.size() ? map_o[k] : NAN);
    const auto peak = t < step.map.heatmap.steps && step.map.heatmap.counts[k] > 0 ? step.map.heatmap.step(t).front().position : kernels::Vec2{NAN, NAN};
    std::printf("  (%6.2f, %6.2f)", peak.x, peak.y);
    if (k < expert.size()) std::printf("   (%7.2f, %6.2f)", expert[k].x, expert[k].y);
    std::printf("\n");
  }
  std::cout << "trajectory: " << plan.points().size() << " poses at 0.1 s over " << static_cast<double>(plan.end_us() - plan.start_us()) * 1e-6 << " s\n";
  std::filesystem::create_directories(a.out);
  const std::string png = a.out + "/step.png";
  report::write_png(png, planner.step_picture());
  std::cout << "wrote " << png << " (heatmap red, collision map yellow, tau^ grey, plan green)\n";
}

}  // namespace

void add_plan(CLI::App& app) {
  auto* cmd = app.add_subcommand("plan", "One step of the hoplan planner on a logged frame: stage times, plan, picture");
  auto a = std::make_shared<PlanArgs>();
  cmd->add_option("--dataset", a->dataset, "A nuPlan-format dataset")->required();
  cmd->add_option("--scenario", a->scenario, "The scenario's token")->required();
  cmd->add_option("--iteration", a->iteration, "The iteration (0.1 s each)")->capture_default_str();
  cmd->add_option("--model", a->settings.model, "Network preset")->capture_default_str();
  cmd->add_option("--weights", a->settings.weights, "Weights .safetensors (default: the model that ships)");
  cmd->add_option("--planner-option", a->settings.options, "KEY=VALUE overrides (as hoplan simulate's), repeatable");
  cmd->add_option("--random-weights", a->random_seed, "Random weights from this seed");
  cmd->add_option("--backend", a->settings.backend, "Kernels: cpu | gl (the GLSL kernels in the GL context)")->capture_default_str();
  cmd->add_option("--out", a->out, "Output folder")->capture_default_str();
  cmd->callback([a] { run_plan(*a); });
}

}  // namespace hoplan::cli
