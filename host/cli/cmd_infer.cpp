// hoplan infer: the network's forward pass on a raster, outputs as .npy.
#include <chrono>
#include <filesystem>
#include <iostream>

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
  int repeat = 3;
};

void run_infer(const InferArgs& a) {
  if (a.weights.empty() == (a.random_seed < 0)) {
    throw std::invalid_argument("give exactly one of --weights W.safetensors and --random-weights SEED");
  }
  const nn::NetworkConfig config = nn::network_preset(a.model);
  std::string note;
  ops::ComputeDevice device = ops::ComputeDevice::open(ops::parse_backend(a.backend), a.gl.options(), &note);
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
  const nn::NetworkOutputs& o = net.forward(input);
  std::cout << "forward: best of " << std::max(1, a.repeat) << " runs " << best << " ms\n";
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
  }
}

}  // namespace

void add_infer(CLI::App& app) {
  auto* cmd = app.add_subcommand("infer", "Run the network on a raster and write its outputs as .npy");
  auto args = std::make_shared<InferArgs>();
  args->gl.add_to(*cmd);
  cmd->add_option("--backend", args->backend, "Kernels: auto | cpu | gl");
  cmd->add_option("--model", args->model, "Preset: hoplan-r50 | hoplan-r18-small")->capture_default_str();
  cmd->add_option("--weights", args->weights, "Weights (.safetensors; names in docs/weights.md)");
  cmd->add_option("--random-weights", args->random_seed, "Random weights from this seed (benchmarking)");
  cmd->add_option("--input", args->input, "Input raster .npy [1, 6, H, W] (default: the demo scene's raster)");
  cmd->add_option("--out", args->out, "Output folder")->capture_default_str();
  cmd->add_option("--repeat", args->repeat, "Timed runs (the best is printed)")->capture_default_str();
  cmd->add_flag("--dump", args->dump, "Also write C1..C5");
  cmd->callback([args] { run_infer(*args); });
}

}  // namespace hoplan::cli
