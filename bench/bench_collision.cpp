// Collision-map benchmarks at the paper's shape: T = 16 Pacifica footprints (19 x 19 at
// 0.5 m/px) over a 224 x 224 non-drivable map. The group convolution on the CPU kernel,
// the direct CPU spec, the GLSL kernel (GPU time from timestamps) and the named peer:
// libtorch's grouped conv2d (groups = T, channels_last, as the issue measured it), same
// threads, same run. Also the other three kernels of the map.
#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>

#include "bench/gl_bench.h"
#include "host/gl/timer.h"
#include "host/ops/collision_ops.h"
#include "host/scene/vehicle.h"
#include "kernels/group_conv.h"
#include "kernels/merge_occupancy.h"
#include "kernels/place_occupancy.h"
#include "kernels/select_points.h"
#include "tests/support/collision_random.h"

#ifdef HOPLAN_HAVE_TORCH
#include <torch/torch.h>
#endif

namespace hoplan::bench {
namespace {

constexpr int kSteps = 16, kSide = 224;

kernels::FootprintSpec pacifica() {
  const auto& v = scene::kPacifica;
  return {v.front_length, v.rear_length, v.width, 0.5, 0, kernels::Coverage::AntiAlias4};
}

struct Inputs {
  Tensor occupancy, kernels;
  Inputs() {
    testing::Random r(3);
    occupancy = testing::random_occupancy(r, kSteps, kSide, kSide);
    std::vector<double> headings;
    for (int t = 0; t < kSteps; ++t) headings.push_back(0.05 * t);
    ops::CollisionOps cpu{ops::ComputeDevice()};
    cpu.footprints(headings, pacifica(), kernels);
  }
};
const Inputs& inputs() {
  static const Inputs in;
  return in;
}

void flops(benchmark::State& state, int k) {
  const double macs = static_cast<double>(kSteps) * kSide * kSide * k * k;
  state.counters["GFLOP/s(direct-equiv)"] =
      benchmark::Counter(2.0 * macs * static_cast<double>(state.iterations()) * 1e-9, benchmark::Counter::kIsRate);
}

void BM_group_conv_cpu(benchmark::State& state) {
  const Inputs& in = inputs();
  Tensor out(in.occupancy.shape());
  const int threads = static_cast<int>(state.range(0));
  kernels::GroupConvScratch scratch;  // kept between calls, as the planner's CollisionOps keeps it
  for (auto _ : state) {
    kernels::group_conv_cpu(in.occupancy.view(), in.kernels.view(), out.view(), threads, &scratch);
    benchmark::DoNotOptimize(out.data());
  }
  flops(state, in.kernels.shape()[2]);
}
BENCHMARK(BM_group_conv_cpu)->Arg(1)->Arg(2)->ArgName("threads")->UseRealTime()->Unit(benchmark::kMillisecond);

void BM_group_conv_cpu_direct_spec(benchmark::State& state) {
  const Inputs& in = inputs();
  Tensor out(in.occupancy.shape());
  for (auto _ : state) {
    kernels::group_conv_direct_cpu(in.occupancy.view(), in.kernels.view(), out.view());
    benchmark::DoNotOptimize(out.data());
  }
  flops(state, in.kernels.shape()[2]);
}
BENCHMARK(BM_group_conv_cpu_direct_spec)->Iterations(3)->Unit(benchmark::kMillisecond);

#ifdef HOPLAN_HAVE_TORCH
void BM_group_conv_libtorch(benchmark::State& state) {
  const Inputs& in = inputs();
  const int threads = static_cast<int>(state.range(0));
  torch::set_num_threads(threads);
  torch::NoGradGuard no_grad;
  const int k = in.kernels.shape()[2];
  auto x = torch::from_blob(const_cast<float*>(in.occupancy.data()), {1, kSteps, kSide, kSide}).clone();
  auto w = torch::from_blob(const_cast<float*>(in.kernels.data()), {kSteps, 1, k, k}).clone();
  x = x.contiguous(torch::MemoryFormat::ChannelsLast);
  w = w.contiguous(torch::MemoryFormat::ChannelsLast);
  auto y = torch::conv2d(x, w, {}, 1, k / 2, 1, kSteps);
  for (auto _ : state) {
    y = torch::conv2d(x, w, {}, 1, k / 2, 1, kSteps);
    benchmark::DoNotOptimize(y.data_ptr());
  }
  flops(state, k);
  // The same answer as hoplan's (sanity, not a test): max |difference|.
  Tensor ours(in.occupancy.shape());
  kernels::group_conv_cpu(in.occupancy.view(), in.kernels.view(), ours.view(), 1);
  auto theirs = y.contiguous();
  double err = 0;
  for (std::size_t i = 0; i < ours.size(); ++i) err = std::max(err, std::abs(double(ours.data()[i]) - theirs.data_ptr<float>()[i]));
  state.counters["max|hoplan-torch|"] = err;
}
BENCHMARK(BM_group_conv_libtorch)->Arg(1)->Arg(2)->ArgName("threads")->UseRealTime()->Unit(benchmark::kMillisecond);
#endif

void BM_group_conv_gl_kernel(benchmark::State& state) {
  auto rt = gl_runtime(state);
  if (!rt) return;
  const Inputs& in = inputs();
  ops::CollisionOps op(ops::ComputeDevice::on(rt));
  const int k = in.kernels.shape()[2];
  op.gl_group_conv_upload(in.occupancy, in.kernels);
  op.gl_group_conv_dispatch(in.occupancy.shape(), k);
  rt->finish();
  gl::GpuTimer timer;
  for (auto _ : state) {
    timer.start();
    op.gl_group_conv_dispatch(in.occupancy.shape(), k);
    timer.stop();
    state.SetIterationTime(timer.elapsed_ns() * 1e-9);
  }
  flops(state, k);
  state.SetLabel(rt->info().renderer);
}
BENCHMARK(BM_group_conv_gl_kernel)->UseManualTime()->Iterations(3)->Unit(benchmark::kMillisecond);

void BM_footprints_cpu(benchmark::State& state) {
  std::vector<double> headings;
  for (int t = 0; t < kSteps; ++t) headings.push_back(0.05 * t);
  ops::CollisionOps cpu{ops::ComputeDevice()};
  Tensor out;
  for (auto _ : state) {
    cpu.footprints(headings, pacifica(), out);
    benchmark::DoNotOptimize(out.data());
  }
}
BENCHMARK(BM_footprints_cpu)->Unit(benchmark::kMicrosecond);

void BM_merge_cpu(benchmark::State& state) {
  const Inputs& in = inputs();
  Tensor plane({1, 1, kSide, kSide}, 0.5f), out(in.occupancy.shape());
  for (auto _ : state) {
    kernels::merge_occupancy_cpu(in.occupancy.view(), plane.view(), plane.view(), out.view());
    benchmark::DoNotOptimize(out.data());
  }
}
BENCHMARK(BM_merge_cpu)->Unit(benchmark::kMicrosecond);

// The agent term on the planner's grid: the network's 16 x 224 x 224 occupancy placed
// 128 rows down on the 280 x 224 collision grid and max-combined with the tracked boxes.
void BM_place_occupancy_cpu(benchmark::State& state) {
  const Inputs& in = inputs();
  const Tensor tracked({1, kSteps, 280, kSide}, 0.25f);
  const kernels::ConstTensorViewF tv = tracked.view();
  Tensor out(tracked.shape());
  for (auto _ : state) {
    kernels::place_occupancy_cpu(in.occupancy.view(), {128, 0}, 0.0f, &tv, out.view());
    benchmark::DoNotOptimize(out.data());
  }
}
BENCHMARK(BM_place_occupancy_cpu)->Unit(benchmark::kMicrosecond);

void BM_place_occupancy_gl_kernel(benchmark::State& state) {
  auto rt = gl_runtime(state);
  if (!rt) return;
  const Inputs& in = inputs();
  ops::CollisionOps op(ops::ComputeDevice::on(rt));
  const Shape agent{1, kSteps, 280, kSide};
  gl::Buffer occupancy;
  occupancy.assign(in.occupancy.data(), in.occupancy.size() * 4);
  op.resident().tracked.reserve(shape_count(agent) * 4);
  op.resident().tracked.fill_zero();
  op.place_resident(occupancy, in.occupancy.shape(), {128, 0}, 0.0f, true, agent);
  rt->finish();
  gl::GpuTimer timer;
  for (auto _ : state) {
    timer.start();
    op.place_resident(occupancy, in.occupancy.shape(), {128, 0}, 0.0f, true, agent);
    timer.stop();
    state.SetIterationTime(timer.elapsed_ns() * 1e-9);
  }
  state.SetLabel(rt->info().renderer);
}
BENCHMARK(BM_place_occupancy_gl_kernel)->UseManualTime()->Iterations(3)->Unit(benchmark::kMillisecond);

void BM_select_cpu(benchmark::State& state) {
  const Inputs& in = inputs();
  const kernels::GridSpec g = kernels::kRasterGrid;
  std::vector<kernels::Vec2> anchors;
  for (int t = 0; t < kSteps; ++t) anchors.push_back({2.0 * t, 0.0});
  kernels::PointSelection sel;
  kernels::SelectScratch scratch;
  for (auto _ : state) {
    if (state.range(0) == 0) {
      kernels::select_nearest_cpu(in.occupancy.view(), g, anchors, 0.3f, 40, sel, 0, &scratch);
    } else {
      kernels::select_top_cpu(in.occupancy.view(), g, 40, sel, 0, &scratch);
    }
    benchmark::DoNotOptimize(sel.points.data());
  }
}
BENCHMARK(BM_select_cpu)->Arg(0)->Arg(1)->ArgName("top")->Unit(benchmark::kMicrosecond);

// The planner's heatmap selection: S_h = 20 highest pixels per step on the 448 x 448
// heatmap grid (0.25 m/px), over a heatmap shaped like the network's: a sigmoid's floor
// everywhere and a Gaussian bump (sigma 1 m) per step along a path ahead.
void BM_select_top_heatmap(benchmark::State& state) {
  const kernels::GridSpec g = kernels::kHeatmapGrid;
  static const Tensor heatmap = [&g] {
    Tensor h({1, kSteps, g.rows, g.cols}, 0.0f);
    testing::Random r(5);
    for (int t = 0; t < kSteps; ++t) {
      const double cx = 0.5 * g.cols + 4.0 * t * (1.0 + 0.1 * t), cy = 0.5 * g.rows + 0.3 * t * t;  // px
      for (int row = 0; row < g.rows; ++row)
        for (int col = 0; col < g.cols; ++col) {
          const double d2 = ((col - cx) * (col - cx) + (row - cy) * (row - cy)) * g.resolution * g.resolution;
          h.at(0, t, row, col) = static_cast<float>(1e-3 * r.uniform(0, 1) + std::exp(-0.5 * d2));
        }
    }
    return h;
  }();
  kernels::PointSelection sel;
  kernels::SelectScratch scratch;
  for (auto _ : state) {
    kernels::select_top_cpu(heatmap.view(), g, 20, sel, static_cast<int>(state.range(0)), &scratch);
    benchmark::DoNotOptimize(sel.points.data());
  }
}
BENCHMARK(BM_select_top_heatmap)->Arg(1)->Arg(2)->ArgName("threads")->UseRealTime()->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace hoplan::bench

BENCHMARK_MAIN();
