// hoplan infer: the network's forward pass on a raster, outputs as .npy.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>

#include "host/cli/commands.h"
#include "host/features/demo_scene.h"
#include "host/nn/network.h"
#include "host/ops/raster_op.h"
#include "host/tensor/npy.h"

namespace hoplan::cli {
namespace {

struct InferArgs {
  GlFlags gl;
  std::string backend = "auto";
  std::string model = "hoplan-r50";
  std::string weights, input, out = "hoplan-infer";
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
  if (a.weights.empty() == (a.random_seed < 0)) {
    throw std::invalid_argument("give exactly one of --weights W.safetensors and --random-weights SEED");
  }
  const nn::NetworkConfig config = nn::network_preset(a.model);
  std::string note;
  const std::string backend = a.backend == "gpu" ? "gl" : a.backend;  // --device gpu
  ops::ComputeDevice device = ops::ComputeDevice::open(ops::parse_backend(backend), a.gl.options(), &note);
  if (!note.empty()) std::cout << "note: " << note << "\n";
  std::cout << "model " << a.model << " (ResNet-" << config.encoder.depth << " x" << config.encoder.width << ", T "
            << config.steps << ") on " << device.describe() << "\n";
  nn::Network net = a.weights.empty()
                        ? nn::Network(config, nn::random_weights(config, static_cast<std::uint32_t>(a.random_seed)), device)
                        : nn::Network::from_file(config, a.weights, device);
  Tensor input;
  if (a.input.empty()) {  // the built-in demo scene's raster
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
  if (a.dump) {
    for (int i = 0; i < 5; ++i) save("C" + std::to_string(i + 1), o.features[static_cast<std::size_t>(i)]);
    for (const auto& [name, level] : net.neck_levels()) save(name, level);
  }
}

}  // namespace

void add_infer(CLI::App& app) {
  auto* cmd = app.add_subcommand("infer", "Run the network on a raster and write its outputs as .npy");
  auto args = std::make_shared<InferArgs>();
  // --device here picks CPU kernels or the GLSL ones (the other commands' --device picks
  // the GL device: HOPLAN_DEVICE still does).
  cmd->add_option("--gl", args->gl.path, "GL path: auto | egl-device | egl-surfaceless | osmesa (env HOPLAN_GL)");
  cmd->add_option("--device,--backend", args->backend, "Kernels: auto | cpu | gpu (the GLSL kernels on the GL device, llvmpipe where there is no GPU; also 'gl')")
      ->capture_default_str();
  cmd->add_option("--model", args->model, "Preset: hoplan-r50 | hoplan-r18-small")->capture_default_str();
  cmd->add_option("--weights", args->weights, "Weights (.safetensors; names in docs/weights.md)");
  cmd->add_option("--random-weights", args->random_seed, "Random weights from this seed (benchmarking)");
  cmd->add_option("--input", args->input, "Input raster .npy [1, 6, H, W] (default: the demo scene's raster)");
  cmd->add_option("--out", args->out, "Output folder")->capture_default_str();
  cmd->add_option("--repeat", args->repeat, "Timed runs (the best is printed)")->capture_default_str();
  cmd->add_flag("--dump", args->dump, "Also write C1..C5 and the neck's levels");
  cmd->add_flag("--profile", args->profile, "Print each step's time and GFLOP/s (one more forward)");
  cmd->callback([args] { run_infer(*args); });
}

}  // namespace hoplan::cli
