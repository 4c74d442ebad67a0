// Scenario-world benchmarks: step 1's feature building per frame (all 6 channels,
// map queries included; CPU on one thread, and the GLSL raster kernel), map queries
// per second on the synthetic town and on nuplan-mini's real-format map, and
// synthetic scenarios generated per minute. Goal: < 1 ms per frame on one core.
#include <benchmark/benchmark.h>

#include <random>

#include "bench/gl_bench.h"
#include "host/features/raster_features.h"
#include "host/nuplan/map_io.h"
#include "host/nuplan/scenarios.h"
#include "host/synth/suite.h"

namespace hoplan::bench {
namespace {

struct World {
  synth::Town town = synth::make_town(4);
  scene::Map map{town.map};
  // A busy scenario (a queue in three lanes, cross traffic, pedestrians) and a turn.
  std::vector<synth::GeneratedLog> logs{synth::generate_log(town, map, "stationary_in_traffic", 0, 4),
                                        synth::generate_log(town, map, "starting_left_turn", 0, 4)};
};
const World& world() {
  static const World w;
  return w;
}

// Frames at 10 Hz with their 0.5 s-step history, as the planner sees them.
std::vector<features::FeatureInput> inputs(const synth::GeneratedLog& g) {
  std::vector<features::FeatureInput> out;
  const auto& f = g.content.frames;
  for (size_t k = 80; k < f.size(); k += 2) {
    features::FeatureInput in{&f[k], {}, g.content.scenes[0].roadblock_ids};
    for (size_t j = 1; j <= 4; ++j) in.past.push_back(&f[k - 10 * j]);
    out.push_back(in);
  }
  return out;
}

void features_run(benchmark::State& state, const ops::ComputeDevice& device) {
  const World& w = world();
  const auto in = inputs(w.logs[static_cast<size_t>(state.range(0))]);
  features::FeatureBuilder b(device);
  Tensor out;
  size_t i = 0, prims = 0;
  for (auto _ : state) {
    b.build(w.map, in[i++ % in.size()], out);
    benchmark::DoNotOptimize(out.data());
    prims = b.last_scene().polygons.size() + b.last_scene().polylines.size() + b.last_scene().boxes.size();
  }
  state.counters["frames/s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["primitives"] = static_cast<double>(prims);
  state.SetLabel(w.logs[static_cast<size_t>(state.range(0))].content.tags[0].type);
}

void BM_features_cpu(benchmark::State& state) { features_run(state, ops::ComputeDevice{}); }
BENCHMARK(BM_features_cpu)->Arg(0)->Arg(1)->ArgName("scenario")->Unit(benchmark::kMicrosecond);

// Only the scene building (queries, transforms, primitives), no rasterization.
void BM_features_primitives_only(benchmark::State& state) {
  const World& w = world();
  const auto in = inputs(w.logs[0]);
  kernels::RasterScene scene;
  size_t i = 0;
  for (auto _ : state) {
    features::build_raster_scene(w.map, in[i++ % in.size()], kernels::kRasterGrid, scene);
    benchmark::DoNotOptimize(scene.polygons.data());
  }
}
BENCHMARK(BM_features_primitives_only)->Unit(benchmark::kMicrosecond);

void BM_features_gl(benchmark::State& state) {
  auto rt = gl_runtime(state);
  if (!rt) return;
  features_run(state, ops::ComputeDevice::on(rt));
}
BENCHMARK(BM_features_gl)->Arg(0)->ArgName("scenario")->Unit(benchmark::kMicrosecond);

// Map queries at random points on and near the roads.
std::vector<scene::Point> query_points(const scene::Map& map, int n) {
  std::mt19937_64 rng(5);
  const auto& lanes = map.data().lanes;
  std::vector<scene::Point> pts;
  for (int i = 0; i < n; ++i) {
    const auto& l = lanes[rng() % lanes.size()];
    const double s = std::uniform_real_distribution<double>(0.0, scene::polyline_length(l.baseline))(rng);
    const scene::Pose p = scene::pose_at(l.baseline, s);
    pts.push_back(scene::to_global(p, {0.0, std::uniform_real_distribution<double>(-8.0, 8.0)(rng)}));
  }
  return pts;
}

template <class F>
void queries(benchmark::State& state, const scene::Map& map, F&& f) {
  const auto pts = query_points(map, 1024);
  size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(f(map, pts[i++ & 1023]));
  state.counters["queries/s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

const scene::Map& mini_map() {
  static const scene::Map m(nuplan::read_map(HOPLAN_FIXTURES "/nuplan-mini/maps", "us-nv-las-vegas-strip"));
  return m;
}
const scene::Map& map_arg(const benchmark::State& s) { return s.range(0) == 0 ? world().map : mini_map(); }

void BM_query_lane_at(benchmark::State& s) {
  queries(s, map_arg(s), [](const scene::Map& m, scene::Point p) { return m.lane_at(p); });
}
void BM_query_nearest_lane(benchmark::State& s) {
  queries(s, map_arg(s), [](const scene::Map& m, scene::Point p) { return m.nearest_lane(p).has_value(); });
}
void BM_query_distance_to_drivable(benchmark::State& s) {
  queries(s, map_arg(s), [](const scene::Map& m, scene::Point p) { return m.distance_to_drivable_area(p); });
}
void BM_query_objects_near_20m(benchmark::State& s) {
  queries(s, map_arg(s), [](const scene::Map& m, scene::Point p) { return m.objects_near(p, 20.0, scene::Layer::Lane).size(); });
}
BENCHMARK(BM_query_lane_at)->Arg(0)->Arg(1)->ArgName("map");
BENCHMARK(BM_query_nearest_lane)->Arg(0)->Arg(1)->ArgName("map");
BENCHMARK(BM_query_distance_to_drivable)->Arg(0)->Arg(1)->ArgName("map");
BENCHMARK(BM_query_objects_near_20m)->Arg(0)->Arg(1)->ArgName("map");

// One synthetic scenario: plan, simulate 40 s at 20 Hz, find the trigger (no disk I/O).
void BM_synth_generate_log(benchmark::State& state) {
  const World& w = world();
  const auto& types = scene::val14_scenario_types();
  int i = 0;
  for (auto _ : state) {
    auto g = synth::generate_log(w.town, w.map, types[static_cast<size_t>(i % 14)], i / 14, 9);
    benchmark::DoNotOptimize(g.content.frames.data());
    ++i;
  }
  state.counters["scenarios/min"] = benchmark::Counter(60.0 * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_synth_generate_log)->Unit(benchmark::kMillisecond)->Iterations(28);

}  // namespace
}  // namespace hoplan::bench

BENCHMARK_MAIN();
