// hoplan infer: the network's forward pass on a raster, outputs as .npy.
#include <chrono>
#include <cstdlib>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>

#include "host/cli/commands.h"
#include "host/features/demo_scene.h"
#include "host/features/raster_features.h"
#include "host/features/training_sample.h"
#include "host/nn/network.h"
#include "host/nuplan/map_io.h"
#include "host/nuplan/scenarios.h"
#include "host/ops/raster_op.h"
#include "host/report/plan_picture.h"
#include "host/tensor/npy.h"

namespace hoplan::cli {
namespace {

struct InferArgs {
  GlFlags gl;
  std::string backend = "auto";
  std::string model = "hoplan-r18-small";
  std::string weights, input, out = "hoplan-infer";
  std::string dataset, scenario;
  int iteration = 0;
  int random_seed = -1;
  bool dump = false;
  bool profile = false;
  int repeat = 3;
};

// One line per step of the last forward, then the totals per kind of step.
void print_profile(const std::vector<nn::LayerTiming>& steps) {
  std::printf("%-24s %-20s %9s %8s %9s\n", "step", "output", "GFLOP", "ms", "GFLOP/s");
  std::map<std::string, std::pair<double, double>> by_kind;  // ms, flops
  double total_ms = 0;
  for (const nn::LayerTiming& t : steps) {
    std::printf("%-24s %-20s %9.3f %8.3f %9.1f\n", t.name.c_str(), t.shape.c_str(), t.flops * 1e-9, t.ms,
                t.flops > 0 ? t.flops * 1e-6 / t.ms : 0.0);
    const std::string kind = t.flops > 0 ? (t.name.rfind("head.trajectory", 0) == 0 ? "fully connected" : "convolution") : t.name;
    by_kind[kind].first += t.ms;
    by_kind[kind].second += t.flops;
    total_ms += t.ms;
  }
  std::printf("\n%-24s %8s %6s %9s\n", "kind", "ms", "share", "GFLOP/s");
  for (const auto& [kind, v] : by_kind) {
    std::printf("%-24s %8.3f %5.1f%% %9.1f\n", kind.c_str(), v.first, 100.0 * v.first / total_ms,
                v.second > 0 ? v.second * 1e-6 / v.first : 0.0);
  }
  std::printf("%-24s %8.3f (profiled, with per-step timing)\n", "total", total_ms);
}

void run_infer(const InferArgs& a) {
  if (!a.weights.empty() && a.random_seed >= 0) {
    throw std::invalid_argument("give at most one of --weights W.safetensors and --random-weights SEED");
  }
  if (!a.input.empty() && !a.dataset.empty()) throw std::invalid_argument("give at most one of --input and --dataset");
  if (a.dataset.empty() != a.scenario.empty()) throw std::invalid_argument("--dataset and --scenario go together");
  const nn::NetworkConfig config = nn::network_preset(a.model);
  const std::string weights = a.weights.empty() && a.random_seed < 0 ? nn::shipped_weights(a.model) : a.weights;
  std::string note;
  ops::ComputeDevice device = ops::ComputeDevice::open(ops::parse_backend(a.backend), a.gl.options(), &note);
  if (!note.empty()) std::cout << "note: " << note << "\n";
  std::cout << "model " << a.model << " (ResNet-" << config.encoder.depth << " x" << config.encoder.width << ", T "
            << config.steps << ") on " << device.describe() << "\n";
  nn::Network net = weights.empty()
                        ? nn::Network(config, nn::random_weights(config, static_cast<std::uint32_t>(a.random_seed)), device)
                        : nn::Network::from_file(config, weights, device);
  std::cout << "weights: " << (weights.empty() ? "random, seed " + std::to_string(a.random_seed) : weights) << "\n";
  Tensor input;
  std::vector<scene::Pose> expert;  // the log's future, when the input is a logged frame
  if (!a.dataset.empty()) {
    const nuplan::Dataset d = nuplan::open_dataset(a.dataset);
    const scene::Scenario s = nuplan::load_scenario_by_token(d, a.dataset, a.scenario);
    if (a.iteration < 0 || a.iteration >= static_cast<int>(s.frames.size()))
      throw std::invalid_argument("--iteration must lie in [0, " + std::to_string(s.frames.size()) + ")");
    const scene::Map map(nuplan::read_map(d.maps_root, s.map_location));
    features::FeatureBuilder builder{ops::ComputeDevice()};
    builder.build(map, features::feature_input(s, a.iteration), input);
    if (features::has_training_future(s, a.iteration)) expert = features::expert_future(s, a.iteration);
    std::cout << "input: scenario " << a.scenario << " (" << s.type << ") iteration " << a.iteration << " "
              << shape_string(input.shape()) << "\n";
  } else if (a.input.empty()) {  // the built-in demo scene's raster
    ops::RasterOp raster{ops::ComputeDevice()};
    raster.run(features::make_demo_scene(), kernels::kRasterGrid, features::kRasterChannels,
               kernels::Coverage::AntiAlias2, input);
    std::cout << "input: the demo scene's raster " << shape_string(input.shape()) << "\n";
  } else {
    input = load_npy(a.input);
    std::cout << "input: " << a.input << " " << shape_string(input.shape()) << "\n";
  }
  double best = 1e30;
  for (int i = 0; i < std::max(1, a.repeat); ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    net.forward(input);
    best = std::min(best, std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  net.set_profiling(a.profile);
  const nn::NetworkOutputs& o = net.forward(input);
  std::printf("forward: best of %d runs %.2f ms, %.2f GFLOP, %.1f GFLOP/s\n", std::max(1, a.repeat), best,
              net.last_forward_flops() * 1e-9, net.last_forward_flops() * 1e-6 / best);
  if (a.profile) print_profile(net.layer_timings());
  std::filesystem::create_directories(a.out);
  auto save = [&](const std::string& name, const Tensor& t) {
    save_npy(a.out + "/" + name + ".npy", t);
    std::cout << "  " << a.out << "/" << name << ".npy " << shape_string(t.shape()) << "\n";
  };
  Tensor traj({1, 1, config.steps, 3});
  traj.storage() = o.trajectory.storage();
  save("trajectory", traj);
  save("heatmap", o.heatmap);
  save("occupancy", o.occupancy);
  // The plan, in words and as a picture.
  const auto peaks = report::heatmap_peaks(o.heatmap);
  std::printf("plan (x, y in m, heading in rad; heatmap peak; expert):\n");
  for (int t : {1, 3, 5, 7, 11, 15}) {
    if (t >= config.steps) continue;
    const float* p = o.trajectory.data() + 3 * t;
    std::printf("  %4.1f s  (%7.2f, %6.2f, %6.3f)  peak (%7.2f, %6.2f)", 0.5 * (t + 1), p[0], p[1], p[2], peaks[static_cast<std::size_t>(t)].x,
                peaks[static_cast<std::size_t>(t)].y);
    if (static_cast<std::size_t>(t) < expert.size())
      std::printf("  expert (%7.2f, %6.2f)", expert[static_cast<std::size_t>(t)].x, expert[static_cast<std::size_t>(t)].y);
    std::printf("\n");
  }
  report::write_png(a.out + "/plan.png", report::plan_picture(input, o.trajectory, o.heatmap, expert));
  std::cout << "  " << a.out << "/plan.png\n";
  if (a.dump) {
    for (int i = 0; i < 5; ++i) save("C" + std::to_string(i + 1), o.features[static_cast<std::size_t>(i)]);
    for (const auto& [name, level] : net.neck_levels()) save(name, level);
  }
}

}  // namespace

void add_infer(CLI::App& app) {
  auto* cmd = app.add_subcommand("infer", "Run the network on a raster and write its outputs as .npy");
  auto args = std::make_shared<InferArgs>();
  args->gl.add_to(*cmd);
  cmd->add_option("--backend", args->backend, "Kernels: auto | cpu | gl (the GLSL kernels in the GL context, llvmpipe where there is no GPU)")
      ->capture_default_str();
  cmd->add_option("--model", args->model, "Preset: hoplan-r50 | hoplan-r18-small")->capture_default_str();
  cmd->add_option("--weights", args->weights, "Weights (.safetensors; names in docs/weights.md; default: the trained model that ships, models/<preset>.safetensors)");
  cmd->add_option("--random-weights", args->random_seed, "Random weights from this seed (benchmarking)");
  cmd->add_option("--input", args->input, "Input raster .npy [1, 6, H, W] (default: the demo scene's raster)");
  cmd->add_option("--dataset", args->dataset, "A nuPlan-format dataset: the input is a frame of one of its scenarios");
  cmd->add_option("--scenario", args->scenario, "With --dataset: the scenario's token");
  cmd->add_option("--iteration", args->iteration, "With --dataset: the scenario's iteration (0.1 s each)")->capture_default_str();
  cmd->add_option("--out", args->out, "Output folder")->capture_default_str();
  cmd->add_option("--repeat", args->repeat, "Timed runs (the best is printed)")->capture_default_str();
  cmd->add_flag("--dump", args->dump, "Also write C1..C5 and the neck's levels");
  cmd->add_flag("--profile", args->profile, "Print each step's time and GFLOP/s (one more forward)");
  cmd->callback([args] { run_infer(*args); });
}

}  // namespace hoplan::cli
