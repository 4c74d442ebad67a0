// The GL device's measured FP32 peak: shaders/fma_peak.comp over enough invocations to
// fill the GPU, GPU time from timestamp queries. The yardstick of the "% of peak"
// figures in bench/README.md (bench_conv2d's and bench_network's GL rows).
#include <benchmark/benchmark.h>

#include "bench/gl_bench.h"
#include "host/gl/timer.h"

namespace hoplan::bench {
namespace {

void BM_gpu_fma_peak(benchmark::State& state) {
  auto rt = gl_runtime(state);
  if (!rt) return;
  const int invocations = static_cast<int>(state.range(0)), iterations = static_cast<int>(state.range(1));
  if (rt->info().renderer.find("llvmpipe") != std::string::npos && invocations > (1 << 16)) {
    state.SkipWithError("software renderer: the small row only");
    return;
  }
  gl::Buffer out(static_cast<std::size_t>(invocations) * 4);
  const gl::Program& prog = rt->programs().get("fma_peak", {256, 1, 1});
  auto run = [&] {
    rt->use(prog, {&out});
    gl::api().Uniform1i(prog.uniform("u_iterations"), iterations);
    gl::api().Uniform1f(prog.uniform("u_seed"), 0.5f);
    rt->dispatch(prog, {invocations, 1, 1});
  };
  run();
  rt->finish();
  const bool timed = gl::GpuTimer::available();
  for (auto _ : state) {
    gl::GpuTimer timer;
    timer.start();
    run();
    timer.stop();
    state.SetIterationTime(timed ? timer.elapsed_ns() * 1e-9 : 0.0);
  }
  const double flops = 64.0 * invocations * iterations;
  state.counters["GFLOP/s"] = benchmark::Counter(flops * 1e-9 * static_cast<double>(state.iterations()),
                                                 benchmark::Counter::kIsRate);
  state.SetLabel(rt->info().renderer + (timed ? " (GPU time)" : " (no timer queries)"));
}

// 1 M invocations x 4096 iterations on a GPU; the small row keeps llvmpipe quick.
BENCHMARK(BM_gpu_fma_peak)->Args({1 << 20, 4096})->UseManualTime()->Iterations(5)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_gpu_fma_peak)->Args({1 << 12, 256})->UseManualTime()->Iterations(2)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace hoplan::bench

BENCHMARK_MAIN();
