// Whole network, batch 1: hoplan's forward vs the same network in libtorch (its
// functional ops, eval-mode BatchNorm), same threads, same run, on CPU; and the GLSL
// forward (wall time). hoplan-r50 at 224 x 224 and hoplan-r18-small.
#include <benchmark/benchmark.h>

#include "bench/gl_bench.h"
#include "host/nn/network.h"
#include "kernels/detail/parallel.h"
#include "tests/equivalence/harness.h"
#include "tests/support/torch_network.h"

namespace hoplan::bench {
namespace {

Tensor input_for(const nn::NetworkConfig& c, int size) {
  testing::Random r(3);
  Tensor t({1, c.encoder.in_channels, size, size});
  for (float& v : t.storage()) v = static_cast<float>(r.uniform(0, 1));
  return t;
}

// hoplan's CPU kernels on `threads` cores (kernels::set_default_threads), as libtorch's row.
void BM_network_hoplan_cpu(benchmark::State& state, std::string preset, int threads) {
  kernels::set_default_threads(threads);
  const nn::NetworkConfig c = nn::network_preset(preset);
  nn::Network net(c, nn::random_weights(c, 1), ops::ComputeDevice());
  const Tensor in = input_for(c, 224);
  net.forward(in);
  for (auto _ : state) benchmark::DoNotOptimize(net.forward(in).heatmap.data());
  kernels::set_default_threads(0);
  state.counters["GFLOP/s"] = benchmark::Counter(net.last_forward_flops() * 1e-9 * static_cast<double>(state.iterations()),
                                                 benchmark::Counter::kIsRate);
}

// libtorch with tensors made once; the input NCHW or channels-last, BatchNorm as is or
// folded (with libtorch 1.13 the fastest is channels-last input, BatchNorm as is).
void BM_network_libtorch_cpu(benchmark::State& state, std::string preset, int threads, bool channels_last, bool folded) {
  torch::set_num_threads(threads);
  const nn::NetworkConfig c = nn::network_preset(preset);
  const auto w = folded ? nn::folded_torch_weights(nn::random_weights(c, 1)) : nn::torch_weights(nn::random_weights(c, 1));
  Tensor in = input_for(c, 224);
  auto x = torch::from_blob(in.data(), {1, c.encoder.in_channels, 224, 224});
  if (channels_last) x = x.contiguous(torch::MemoryFormat::ChannelsLast);
  nn::torch_forward(c, w, x);
  for (auto _ : state) benchmark::DoNotOptimize(nn::torch_forward(c, w, x).heatmap.data_ptr());
  nn::Network same(c, nn::random_weights(c, 1), ops::ComputeDevice());  // for the FLOP count
  same.forward(input_for(c, 224));
  state.counters["GFLOP/s"] = benchmark::Counter(same.last_forward_flops() * 1e-9 * static_cast<double>(state.iterations()),
                                                 benchmark::Counter::kIsRate);
}

void BM_network_hoplan_gl(benchmark::State& state, std::string preset) {
  auto rt = gl_runtime(state);
  if (!rt) return;
  const nn::NetworkConfig c = nn::network_preset(preset);
  nn::Network net(c, nn::random_weights(c, 1), ops::ComputeDevice::on(rt));
  net.set_download_features(false);  // the three outputs come back, C1..C5 stay on the device
  const Tensor in = input_for(c, 224);
  net.forward(in);
  for (auto _ : state) benchmark::DoNotOptimize(net.forward(in).heatmap.data());
  state.counters["GFLOP/s"] = benchmark::Counter(net.last_forward_flops() * 1e-9 * static_cast<double>(state.iterations()),
                                                 benchmark::Counter::kIsRate);
  state.SetLabel(rt->info().renderer + " (wall: input up, three outputs down)");
}

const bool registered = [] {
  for (const char* preset : {"hoplan-r50", "hoplan-r18-small"}) {
    const std::string p = preset;
    for (int threads : {2, 1}) {
      const std::string t = "/threads:" + std::to_string(threads);
      benchmark::RegisterBenchmark(("BM_network_hoplan_cpu/" + p + t).c_str(), BM_network_hoplan_cpu, p, threads)
          ->UseRealTime()->Unit(benchmark::kMillisecond);
      for (const auto& [cl, folded] : {std::pair{true, false}, std::pair{false, false}, std::pair{true, true}}) {
        const std::string variant = std::string(cl ? "/channels_last" : "/nchw") + (folded ? "/bn_folded" : "/bn");
        benchmark::RegisterBenchmark(("BM_network_libtorch_cpu/" + p + variant + t).c_str(), BM_network_libtorch_cpu, p,
                                     threads, cl, folded)
            ->UseRealTime()->Unit(benchmark::kMillisecond);
      }
    }
  }
  for (const char* preset : {"hoplan-r18-small", "hoplan-r50"}) {
    benchmark::RegisterBenchmark((std::string("BM_network_hoplan_gl/") + preset).c_str(), BM_network_hoplan_gl,
                                 std::string(preset))
        ->UseRealTime()->Iterations(3)->Unit(benchmark::kMillisecond);
  }
  return true;
}();

}  // namespace
}  // namespace hoplan::bench

BENCHMARK_MAIN();
