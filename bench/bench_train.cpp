// Training speed (issue 15): the loader (cache read, perturbation, raster, targets) and
// one training step of hoplan-r18-small (forward, eq. 6-9 losses, backward, Adam) at
// the paper's 224 x 224 input. bench/train_step_peer.py is the same step in PyTorch's
// Python API; bench/compare_train.sh runs both on the same threads.
//   HOPLAN_BENCH_CACHE=CACHE  a training cache to load from (default: a small one is
//                             built from a generated synthetic suite under /tmp)
#include <benchmark/benchmark.h>
#include <malloc.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>

#include "host/synth/suite.h"
#include "host/train/cache.h"
#include "host/train/loader.h"
#include "host/train/model.h"

namespace {

using namespace hoplan;

const std::string& bench_cache() {
  static const std::string path = [] {
    if (const char* env = std::getenv("HOPLAN_BENCH_CACHE"); env && *env) return std::string(env);
    const std::filesystem::path root = std::filesystem::temp_directory_path() / ("hoplan-bench-train-" + std::to_string(::getpid()));
    synth::SuiteOptions s;
    s.types = {"following_lane_with_lead", "starting_left_turn", "near_multiple_vehicles"};
    s.per_type = 2;
    s.seed = 11;
    s.town_seed = 70;
    s.out_dir = (root / "suite").string();
    synth::generate_suite(s);
    train::CacheOptions c;
    c.dataset = s.out_dir;
    c.out = (root / "bench.cache").string();
    c.every = 5;
    c.val_fraction = 0;
    train::build_cache(c);
    return c.out;
  }();
  return path;
}

// Samples per second of one loader thread, perturbing every sample (the costlier case).
void BM_train_loader_sample(benchmark::State& state) {
  const train::Cache cache(bench_cache());
  const auto frames = cache.frames("train");
  features::SampleBuilder builder;
  features::TrainingSample sample;
  std::size_t i = 0;
  for (auto _ : state) {
    bool perturbed = false;
    train::build_planned_sample(cache, builder, {frames[i % frames.size()].id, i, true}, sample, perturbed);
    benchmark::DoNotOptimize(sample.heatmap.data());
    ++i;
  }
  state.counters["samples/s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_train_loader_sample)->Unit(benchmark::kMillisecond)->UseRealTime();

// One training step on a batch made once (the loader's output shape), `threads` torch
// threads.
void BM_train_step(benchmark::State& state) {
  const int batch = static_cast<int>(state.range(0));
  torch::set_num_threads(static_cast<int>(state.range(1)));
  const nn::NetworkConfig c = nn::network_preset("hoplan-r18-small");
  train::Model model(c, 1);
  torch::optim::Adam opt(model.parameters(), torch::optim::AdamOptions(2e-4).weight_decay(5e-4));
  torch::manual_seed(0);
  const auto input = torch::rand({batch, 6, 224, 224});
  const auto traj = torch::randn({batch, 48}) * 10;
  auto heat = torch::zeros({batch, 16, 448, 448}).contiguous(torch::MemoryFormat::ChannelsLast);
  for (int b = 0; b < batch; ++b)
    for (int t = 0; t < 16; ++t) heat.index_put_({b, t, 224 - 4 * t, 224}, 1.0f);
  const auto occ = (torch::rand({batch, 16, 224, 224}) > 0.97).to(torch::kFloat32);
  const train::LossWeights w;
  auto step = [&] {
    const train::Outputs o = model.forward(input, true);
    const train::Losses l = train::compute_losses(o, traj, heat, occ, w);
    opt.zero_grad();
    l.total.backward();
    opt.step();
    return l.total.item<float>();
  };
  for (int i = 0; i < 2; ++i) step();  // warm: allocator and oneDNN primitives
  for (auto _ : state) benchmark::DoNotOptimize(step());
  state.counters["samples/s"] = benchmark::Counter(static_cast<double>(state.iterations()) * batch, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_train_step)->ArgNames({"batch", "threads"})->Args({8, 2})->Args({32, 2})->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

int main(int argc, char** argv) {
  // As hoplan-train does (host/cli/train_main.cpp): big tensors stay on the heap.
  mallopt(M_MMAP_MAX, 0);
  mallopt(M_TRIM_THRESHOLD, -1);
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
