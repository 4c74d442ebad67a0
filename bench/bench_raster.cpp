// Raster benchmarks: the realistic scene (60 lane polygons x 40 vertices,
// 60 polylines x 20 points, 40 boxes into 6 x 224 x 224), on the CPU kernel (one
// thread), on the GLSL kernel (GPU time from GL_TIMESTAMP queries, and wall time with
// upload and read-back), and on the peer: OpenCV's fillPoly / polylines, the drawing
// calls nuPlan-style Python raster builders make, here called from C++ (no Python cost).
#include <benchmark/benchmark.h>

#include "bench/gl_bench.h"
#include "host/features/demo_scene.h"
#include "host/gl/timer.h"
#include "host/ops/raster_op.h"

#ifdef HOPLAN_HAVE_OPENCV
#include <opencv2/imgproc.hpp>
#endif

namespace hoplan::bench {
namespace {

using kernels::Coverage;
constexpr int kChannels = features::kRasterChannels;

Coverage coverage_arg(const benchmark::State& state) { return static_cast<Coverage>(state.range(0)); }

void label(benchmark::State& state, const kernels::PreparedRaster& p) {
  state.counters["prims"] = static_cast<double>(p.primitives.size());
  state.counters["edges"] = static_cast<double>(p.edges.size());
  state.counters["scenes/s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

// Everything a planning step pays: setup (validate, transform, clip, snap), clearing
// the output and the coverage kernel.
void run_raster_cpu(benchmark::State& state, const kernels::RasterScene& scene) {
  kernels::PreparedRaster prepared;
  kernels::RasterPrepareScratch prepare_scratch;  // kept between steps, as ops::RasterOp keeps them
  kernels::RasterScratch scan_scratch;
  Tensor out({1, kChannels, 224, 224});
  for (auto _ : state) {
    kernels::prepare_raster(scene, kernels::kRasterGrid, kChannels, coverage_arg(state), prepared, &prepare_scratch);
    out.fill(0.0f);
    kernels::rasterize_cpu(prepared, out.view(), &scan_scratch);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  label(state, prepared);
}

void BM_raster_cpu(benchmark::State& state) { run_raster_cpu(state, features::make_benchmark_scene(1)); }
BENCHMARK(BM_raster_cpu)->Arg(1)->Arg(2)->Arg(4)->ArgName("samples")->Unit(benchmark::kMicrosecond);

// The coverage kernel alone, on a prepared scene (output cleared each time).
void BM_raster_cpu_kernel_only(benchmark::State& state) {
  const kernels::PreparedRaster prepared =
      kernels::prepare_raster(features::make_benchmark_scene(1), kernels::kRasterGrid, kChannels, coverage_arg(state));
  kernels::RasterScratch scan_scratch;
  Tensor out({1, kChannels, 224, 224});
  for (auto _ : state) {
    out.fill(0.0f);
    kernels::rasterize_cpu(prepared, out.view(), &scan_scratch);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  label(state, prepared);
}
BENCHMARK(BM_raster_cpu_kernel_only)->Arg(1)->Arg(2)->Arg(4)->ArgName("samples")->Unit(benchmark::kMicrosecond);

// Where the time goes: the same scene's lane polygons, polylines or boxes alone (setup,
// clear and kernel, as BM_raster_cpu). range(1): 0 polygons, 1 polylines, 2 boxes.
// The benchmark scene with only its polygons (0), polylines (1) or boxes (2); 3: whole.
kernels::RasterScene scene_of_kind(int kind) {
  kernels::RasterScene scene = features::make_benchmark_scene(1);
  if (kind != 3 && kind != 0) scene.polygons.clear();
  if (kind != 3 && kind != 1) scene.polylines.clear();
  if (kind != 3 && kind != 2) scene.boxes.clear();
  return scene;
}

void BM_raster_cpu_by_kind(benchmark::State& state) {
  const int kind = static_cast<int>(state.range(1));
  run_raster_cpu(state, scene_of_kind(kind));
  state.SetLabel(kind == 0 ? "polygons" : kind == 1 ? "polylines" : "boxes");
}
BENCHMARK(BM_raster_cpu_by_kind)->ArgsProduct({{1, 2}, {0, 1, 2}})->ArgNames({"samples", "kind"})->Unit(benchmark::kMicrosecond);

// Setup alone; range(1) as BM_raster_cpu_by_kind, or 3 for the whole scene.
void BM_raster_cpu_setup_only(benchmark::State& state) {
  const kernels::RasterScene scene = scene_of_kind(static_cast<int>(state.range(1)));
  kernels::PreparedRaster prepared;
  kernels::RasterPrepareScratch scratch;
  for (auto _ : state) {
    kernels::prepare_raster(scene, kernels::kRasterGrid, kChannels, coverage_arg(state), prepared, &scratch);
    benchmark::DoNotOptimize(prepared.edges.data());
  }
  label(state, prepared);
}
BENCHMARK(BM_raster_cpu_setup_only)->ArgsProduct({{1}, {3, 0, 1, 2}})->ArgNames({"samples", "kind"})->Unit(benchmark::kMicrosecond);

// GPU time of the coverage dispatch alone (inputs resident), from timestamp queries.
void BM_raster_gl_kernel(benchmark::State& state) {
  auto rt = gl_runtime(state);
  if (!rt) return;
  const kernels::PreparedRaster p =
      kernels::prepare_raster(features::make_benchmark_scene(1), kernels::kRasterGrid, kChannels, coverage_arg(state));
  ops::RasterOp op(ops::ComputeDevice::on(rt));
  op.gl_upload(p, true);
  op.gl_dispatch(p);  // compile and warm up
  rt->finish();
  gl::GpuTimer timer;
  for (auto _ : state) {
    timer.start();
    op.gl_dispatch(p);
    timer.stop();
    state.SetIterationTime(timer.elapsed_ns() * 1e-9);
  }
  label(state, p);
  state.SetLabel(rt->info().renderer);
}
BENCHMARK(BM_raster_gl_kernel)->Arg(1)->Arg(2)->Arg(4)->ArgName("samples")->UseManualTime()->Unit(benchmark::kMicrosecond);

// Wall time of a whole GL raster: setup, upload, clear, dispatch, read-back.
void BM_raster_gl_wall(benchmark::State& state) {
  auto rt = gl_runtime(state);
  if (!rt) return;
  const kernels::RasterScene scene = features::make_benchmark_scene(1);
  ops::RasterOp op(ops::ComputeDevice::on(rt));
  Tensor out;
  op.run(scene, kernels::kRasterGrid, kChannels, coverage_arg(state), out);  // warm-up
  for (auto _ : state) {
    op.run(scene, kernels::kRasterGrid, kChannels, coverage_arg(state), out);
    benchmark::DoNotOptimize(out.data());
  }
  label(state, op.last_prepared());
  state.SetLabel(rt->info().renderer);
}
BENCHMARK(BM_raster_gl_wall)->Arg(1)->ArgName("samples")->UseRealTime()->Unit(benchmark::kMicrosecond);

#ifdef HOPLAN_HAVE_OPENCV
// The peer: the same scene drawn with OpenCV into six CV_32F planes, integer pixel
// coordinates as the Python builders pass them (LINE_8), or LINE_AA with 8 bits of
// subpixel shift. Polylines are cv::polylines with a 1 px thickness (0.5 m); boxes are
// fillConvexPoly. OpenCV overwrites rather than max-combines, which only makes it cheaper.
void BM_raster_opencv(benchmark::State& state) {
  const kernels::RasterScene scene = features::make_benchmark_scene(1);
  const kernels::GridSpec g = kernels::kRasterGrid;
  const bool aa = state.range(0) != 1;
  const int shift = aa ? 8 : 0;
  const double scale = aa ? 256.0 : 1.0;
  std::vector<cv::Mat> planes(kChannels);
  std::vector<cv::Point> pts;
  auto to_cv = [&](kernels::Vec2 p) {
    const kernels::Vec2 uv = g.to_pixel(p);
    return cv::Point(static_cast<int>(std::lround(uv.x * scale - (aa ? 0 : 0.5))),
                     static_cast<int>(std::lround(uv.y * scale - (aa ? 0 : 0.5))));
  };
  const int line_type = aa ? cv::LINE_AA : cv::LINE_8;
  for (auto _ : state) {
    for (auto& m : planes) m = cv::Mat::zeros(224, 224, CV_32F);
    for (const auto& poly : scene.polygons) {
      pts.clear();
      for (const auto& p : poly.points) pts.push_back(to_cv(p));
      const cv::Point* ptr = pts.data();
      const int n = static_cast<int>(pts.size());
      cv::fillPoly(planes[poly.channel], &ptr, &n, 1, cv::Scalar(poly.value), line_type, shift);
    }
    for (const auto& line : scene.polylines) {
      pts.clear();
      for (const auto& p : line.points) pts.push_back(to_cv(p));
      const cv::Point* ptr = pts.data();
      const int n = static_cast<int>(pts.size());
      cv::polylines(planes[line.channel], &ptr, &n, 1, false, cv::Scalar(line.value), 1, line_type, shift);
    }
    for (const auto& b : scene.boxes) {
      const double c = std::cos(b.heading), s = std::sin(b.heading);
      cv::Point corners[4];
      const double d[4][2] = {{1, 1}, {-1, 1}, {-1, -1}, {1, -1}};
      for (int k = 0; k < 4; ++k) {
        const double lx = 0.5 * b.length * d[k][0], ly = 0.5 * b.width * d[k][1];
        corners[k] = to_cv({b.center.x + c * lx - s * ly, b.center.y + s * lx + c * ly});
      }
      cv::fillConvexPoly(planes[b.channel], corners, 4, cv::Scalar(b.value), line_type, shift);
    }
    benchmark::DoNotOptimize(planes[0].data);
    benchmark::ClobberMemory();
  }
  state.counters["scenes/s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_raster_opencv)->Arg(1)->Arg(2)->ArgName("samples")->Unit(benchmark::kMicrosecond);

// The peer making what hoplan's 2x2 mode makes (4 samples a pixel, each inside or not):
// the scene drawn with LINE_8 at twice the resolution (polylines 2 px thick there), then
// each plane averaged down 2x2 by cv::resize(INTER_AREA).
void BM_raster_opencv_supersampled(benchmark::State& state) {
  const kernels::RasterScene scene = features::make_benchmark_scene(1);
  const kernels::GridSpec g = kernels::kRasterGrid;
  constexpr int kScale = 2;
  std::vector<cv::Mat> planes(kChannels), small(kChannels);
  std::vector<cv::Point> pts;
  auto to_cv = [&](kernels::Vec2 p) {
    const kernels::Vec2 uv = g.to_pixel(p);
    return cv::Point(static_cast<int>(std::lround(uv.x * kScale - 0.5)), static_cast<int>(std::lround(uv.y * kScale - 0.5)));
  };
  for (auto _ : state) {
    for (auto& m : planes) m = cv::Mat::zeros(224 * kScale, 224 * kScale, CV_32F);
    for (const auto& poly : scene.polygons) {
      pts.clear();
      for (const auto& p : poly.points) pts.push_back(to_cv(p));
      const cv::Point* ptr = pts.data();
      const int n = static_cast<int>(pts.size());
      cv::fillPoly(planes[poly.channel], &ptr, &n, 1, cv::Scalar(poly.value), cv::LINE_8);
    }
    for (const auto& line : scene.polylines) {
      pts.clear();
      for (const auto& p : line.points) pts.push_back(to_cv(p));
      const cv::Point* ptr = pts.data();
      const int n = static_cast<int>(pts.size());
      cv::polylines(planes[line.channel], &ptr, &n, 1, false, cv::Scalar(line.value), kScale, cv::LINE_8);
    }
    for (const auto& b : scene.boxes) {
      const double c = std::cos(b.heading), s = std::sin(b.heading);
      cv::Point corners[4];
      const double d[4][2] = {{1, 1}, {-1, 1}, {-1, -1}, {1, -1}};
      for (int k = 0; k < 4; ++k) {
        const double lx = 0.5 * b.length * d[k][0], ly = 0.5 * b.width * d[k][1];
        corners[k] = to_cv({b.center.x + c * lx - s * ly, b.center.y + s * lx + c * ly});
      }
      cv::fillConvexPoly(planes[b.channel], corners, 4, cv::Scalar(b.value), cv::LINE_8);
    }
    for (int c = 0; c < kChannels; ++c) cv::resize(planes[c], small[c], cv::Size(224, 224), 0, 0, cv::INTER_AREA);
    benchmark::DoNotOptimize(small[0].data);
    benchmark::ClobberMemory();
  }
  state.counters["scenes/s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_raster_opencv_supersampled)->Arg(2)->ArgName("samples")->Unit(benchmark::kMicrosecond);
#endif

}  // namespace
}  // namespace hoplan::bench

BENCHMARK_MAIN();
