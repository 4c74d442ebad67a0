// conv2d: hoplan's CPU kernel vs libtorch's conv2d (the named peer of the network
// issue), same threads, same run, on ResNet-50 layer shapes at a 224 x 224 input; and
// the GLSL kernel (GPU time from timestamps). GFLOP/s = 2 * MACs / time.
#include <benchmark/benchmark.h>

#include <chrono>

#include "bench/gl_bench.h"
#include "host/gl/timer.h"
#include "host/ops/conv2d_op.h"
#include "kernels/conv2d.h"
#include "kernels/detail/conv2d_algorithms.h"
#include "kernels/upsample2x.h"
#include "tests/equivalence/harness.h"

#ifdef HOPLAN_HAVE_TORCH
#include <torch/torch.h>
#endif

namespace hoplan::bench {
namespace {

struct Layer {
  const char* name;
  int cin, cout, size, k, stride, groups;
};
// ResNet-50 at 224: the stem, a bottleneck's 1x1 and 3x3 at each stage; the neck.
const Layer kLayers[] = {
    {"stem_7x7s2_3-64@224", 3, 64, 224, 7, 2, 1},   {"l1_1x1_64-256@56", 64, 256, 56, 1, 1, 1},
    {"l1_3x3_64-64@56", 64, 64, 56, 3, 1, 1},       {"l2_3x3_128-128@28", 128, 128, 28, 3, 1, 1},
    {"l3_3x3_256-256@14", 256, 256, 14, 3, 1, 1},   {"l4_1x1_2048-512@7", 2048, 512, 7, 1, 1, 1},
    {"l4_3x3_512-512@7", 512, 512, 7, 3, 1, 1},
    // the neck and heads of hoplan-r50
    {"neck_heat_3x3_32-16@448", 32, 16, 448, 3, 1, 1}, {"neck_full_3x3_32-32@224", 32, 32, 224, 3, 1, 1},
    {"head_1x1_16-16@448", 16, 16, 448, 1, 1, 1},
};

struct Case {
  Tensor in, w;
  std::vector<float> bias;
  kernels::Conv2dParams p;
  double macs = 0;
};

Case make(const Layer& l) {
  testing::Random r(1);
  Case c;
  c.in = Tensor({1, l.cin, l.size, l.size});
  c.w = Tensor({l.cout, l.cin / l.groups, l.k, l.k});
  for (float& v : c.in.storage()) v = static_cast<float>(r.uniform(-1, 1));
  for (float& v : c.w.storage()) v = static_cast<float>(r.uniform(-0.1, 0.1));
  c.bias.assign(static_cast<std::size_t>(l.cout), 0.1f);
  c.p.stride_h = c.p.stride_w = l.stride;
  c.p.pad_h = c.p.pad_w = l.k / 2;
  c.p.groups = l.groups;
  c.p.relu = true;
  const auto o = kernels::conv2d_output_shape(c.in.shape(), c.w.shape(), c.p);
  c.macs = static_cast<double>(o[1]) * o[2] * o[3] * (l.cin / l.groups) * l.k * l.k;
  return c;
}

void gflops(benchmark::State& state, double macs) {
  state.counters["GFLOP/s"] = benchmark::Counter(2.0 * macs * static_cast<double>(state.iterations()) * 1e-9,
                                                 benchmark::Counter::kIsRate);
}

void BM_conv2d_cpu(benchmark::State& state, Layer l, int threads) {
  Case c = make(l);
  Tensor out(kernels::conv2d_output_shape(c.in.shape(), c.w.shape(), c.p));
  kernels::Conv2dScratch scratch;
  const auto packed = kernels::conv2d_pack_weights(c.w.view(), c.p);  // once, as the network does at load
  for (auto _ : state) {
    kernels::conv2d_cpu(c.in.view(), c.w.view(), c.bias, nullptr, c.p, out.view(), scratch, threads, &packed);
    benchmark::DoNotOptimize(out.data());
  }
  gflops(state, c.macs);
}

// The same without the Winograd kernel (3x3 stride-1 layers): what it gains.
void BM_conv2d_cpu_no_winograd(benchmark::State& state, Layer l, int threads) {
  kernels::detail::allow_winograd(false);
  BM_conv2d_cpu(state, l, threads);
  kernels::detail::allow_winograd(true);
}

// The neck's last levels as hoplan-r50 runs them: the bilinear upsample2x of a [1, 32, S,
// S] level, a 3x3 with ReLU and, for neck.heat, the heatmap head (1x1, 16 -> 16, sigmoid).
// fused = kernels::conv2d_upsampled_cpu (the upsampled rows made as the 3x3 reads them);
// two_pass = upsample2x_cpu into a buffer, then the convolution(s) (before 2026-12-26).
void BM_upsampled_conv_cpu(benchmark::State& state, int size, int cout, bool head, bool fused, int threads) {
  testing::Random r(2);
  Tensor in({1, 32, size, size}), w({cout, 32, 3, 3}), w2({16, cout, 1, 1}), up({1, 32, 2 * size, 2 * size});
  for (Tensor* t : {&in, &w, &w2}) {
    for (float& v : t->storage()) v = static_cast<float>(r.uniform(-0.2, 0.2));
  }
  const std::vector<float> bias(static_cast<std::size_t>(cout), 0.1f), bias2(16, 0.0f);
  kernels::Conv2dParams p, tp;
  p.pad_h = p.pad_w = 1;
  p.relu = true;
  tp.sigmoid = true;
  const auto packed = kernels::conv2d_pack_weights(w.view(), p);
  const auto packed2 = kernels::conv2d_pack_weights(w2.view(), tp);
  const kernels::Conv2dTail tail{w2.view(), bias2, tp, &packed2};
  Tensor out({1, head ? 16 : cout, 2 * size, 2 * size});
  kernels::Conv2dTailScratch scratch;
  std::vector<float> rows;
  for (auto _ : state) {
    if (fused) {
      kernels::conv2d_upsampled_cpu(in.view(), w.view(), bias, p, head ? &tail : nullptr, out.view(), scratch, threads, &packed);
    } else {
      kernels::upsample2x_cpu(in.view(), kernels::UpsampleMode::Bilinear, up.view(), threads, &rows);
      if (head) kernels::conv2d_with_tail_cpu(up.view(), w.view(), bias, p, tail, out.view(), scratch, threads, &packed);
      else kernels::conv2d_cpu(up.view(), w.view(), bias, nullptr, p, out.view(), scratch.first, threads, &packed);
    }
    benchmark::DoNotOptimize(out.data());
  }
  const double px = 4.0 * size * size;
  gflops(state, px * cout * 32 * 9 + (head ? px * 16 * cout : 0.0));
}

#ifdef HOPLAN_HAVE_TORCH
void BM_conv2d_libtorch(benchmark::State& state, Layer l, int threads) {
  Case c = make(l);
  torch::set_num_threads(threads);
  torch::NoGradGuard no_grad;
  auto x = torch::from_blob(c.in.data(), {1, l.cin, l.size, l.size}).clone();
  auto w = torch::from_blob(c.w.data(), {l.cout, l.cin / l.groups, l.k, l.k}).clone();
  auto b = torch::from_blob(c.bias.data(), {l.cout}).clone();
  auto y = torch::relu(torch::conv2d(x, w, b, l.stride, l.k / 2, 1, l.groups));
  for (auto _ : state) {
    y = torch::conv2d(x, w, b, l.stride, l.k / 2, 1, l.groups).relu_();
    benchmark::DoNotOptimize(y.data_ptr());
  }
  gflops(state, c.macs);
}
#endif

// The GLSL kernel with everything resident on the device (as the network runs it): GPU
// time from timestamp queries, wall time where the GL has none.
void BM_conv2d_gl(benchmark::State& state, Layer l) {
  auto rt = gl_runtime(state);
  if (!rt) return;
  Case c = make(l);
  ops::Conv2dOp op(ops::ComputeDevice::on(rt));
  gl::GpuTensor in, w, out;
  in.upload_f32(c.in.data(), c.in.shape());
  w.upload_f32(c.w.data(), c.w.shape());
  gl::Buffer bias;
  bias.assign(c.bias.data(), c.bias.size() * 4);
  op.run_gpu(in, w, &bias, nullptr, c.p, out);  // compile, allocate
  rt->finish();
  const bool timed = gl::GpuTimer::available();
  for (auto _ : state) {
    gl::GpuTimer timer;
    const auto t0 = std::chrono::steady_clock::now();
    timer.start();
    op.run_gpu(in, w, &bias, nullptr, c.p, out);
    timer.stop();
    rt->finish();
    state.SetIterationTime(timed ? timer.elapsed_ns() * 1e-9
                                 : std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  gflops(state, c.macs);
  state.SetLabel(rt->info().renderer + (timed ? " (GPU time, resident)" : " (wall, resident)"));
}

const bool registered = [] {
  for (const Layer& l : kLayers) {
    for (int threads : {1, 2}) {
      benchmark::RegisterBenchmark((std::string("BM_conv2d_cpu/") + l.name + "/threads:" + std::to_string(threads)).c_str(),
                                   BM_conv2d_cpu, l, threads)->UseRealTime()->Unit(benchmark::kMillisecond);
      if (l.k == 3 && l.stride == 1) {
        benchmark::RegisterBenchmark(
            (std::string("BM_conv2d_cpu_no_winograd/") + l.name + "/threads:" + std::to_string(threads)).c_str(),
            BM_conv2d_cpu_no_winograd, l, threads)->UseRealTime()->Unit(benchmark::kMillisecond);
      }
#ifdef HOPLAN_HAVE_TORCH
      benchmark::RegisterBenchmark((std::string("BM_conv2d_libtorch/") + l.name + "/threads:" + std::to_string(threads)).c_str(),
                                   BM_conv2d_libtorch, l, threads)->UseRealTime()->Unit(benchmark::kMillisecond);
#endif
    }
  }
  for (int threads : {1, 2}) {
    for (bool fused : {true, false}) {
      const std::string t = std::string(fused ? "fused" : "two_pass") + "/threads:" + std::to_string(threads);
      benchmark::RegisterBenchmark(("BM_upsampled_conv_cpu/neck_heat+head@224->448/" + t).c_str(), BM_upsampled_conv_cpu,
                                   224, 16, true, fused, threads)->UseRealTime()->Unit(benchmark::kMillisecond);
      benchmark::RegisterBenchmark(("BM_upsampled_conv_cpu/neck_full@112->224/" + t).c_str(), BM_upsampled_conv_cpu, 112,
                                   32, false, fused, threads)->UseRealTime()->Unit(benchmark::kMillisecond);
    }
  }
  for (const Layer& l : kLayers) {
    benchmark::RegisterBenchmark((std::string("BM_conv2d_gl/") + l.name).c_str(), BM_conv2d_gl, l)
        ->UseManualTime()->Iterations(3)->Unit(benchmark::kMillisecond);
  }
  return true;
}();

}  // namespace
}  // namespace hoplan::bench

BENCHMARK_MAIN();
