// The nearest-neighbour-copy yardstick: for each sampled frame of a judging suite, the
// training frame whose raster is nearest (L2 over the 6 channels pooled 8 x 8 to
// 28 x 28) lends its expert's position 8 s on, in its own ego frame; the error of that
// copy against the judged frame's own expert says how much a suite can be solved by
// recall. A learned planner that cannot beat it has learned nothing. Constant velocity
// and standing still are printed beside it.
//
//   nn_copy --train DIR --judge DIR [--every K] [--horizon S]
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "host/features/raster_features.h"
#include "host/nuplan/map_io.h"
#include "host/nuplan/scenarios.h"

namespace hoplan::bench {
namespace {

constexpr int kPool = 8;

struct Sample {
  std::vector<float> pooled;  // [6, 28, 28]
  scene::Point endpoint;      // expert at +horizon in the ego frame
  double speed = 0.0;
};

std::vector<Sample> sample_suite(const std::string& dir, int every, double horizon) {
  const nuplan::Dataset d = nuplan::open_dataset(dir);
  const auto refs = nuplan::find_scenarios(d, nuplan::ScenarioFilter::challenge());
  if (refs.empty()) throw std::invalid_argument(dir + ": no scenarios");
  std::vector<Sample> out;
  features::FeatureBuilder builder{ops::ComputeDevice{}};
  std::string map_name;
  std::unique_ptr<scene::Map> map;
  Tensor raster;
  const int ahead = static_cast<int>(std::lround(horizon / 0.1));
  for (const auto& r : refs) {
    if (r.map_name != map_name) map = std::make_unique<scene::Map>(nuplan::read_map(d.maps_root, r.map_name)), map_name = r.map_name;
    const nuplan::LogReader log(r.db_path);
    const scene::Scenario s = nuplan::load_scenario(log, r);
    std::vector<const scene::Frame*> all;
    for (const auto& f : s.frames) all.push_back(&f);
    for (const auto& f : s.future) all.push_back(&f);
    for (int k = 0; k < static_cast<int>(s.frames.size()); k += every) {
      if (k + ahead >= static_cast<int>(all.size())) break;
      builder.build(*map, features::feature_input(s, k), raster);
      const auto& shape = raster.shape();
      const int64_t c = shape[1], h = shape[2], w = shape[3];
      Sample smp;
      smp.pooled.assign(static_cast<size_t>(c * (h / kPool) * (w / kPool)), 0.0f);
      for (int64_t ch = 0; ch < c; ++ch)
        for (int64_t y = 0; y < h; ++y)
          for (int64_t x = 0; x < w; ++x)
            smp.pooled[static_cast<size_t>((ch * (h / kPool) + y / kPool) * (w / kPool) + x / kPool)] +=
                raster.data()[(ch * h + y) * w + x] / (kPool * kPool);
      const scene::Pose& ego = s.frames[static_cast<size_t>(k)].ego.rear_axle;
      smp.endpoint = scene::to_local(ego, all[static_cast<size_t>(k + ahead)]->ego.rear_axle.point());
      smp.speed = s.frames[static_cast<size_t>(k)].ego.speed();
      out.push_back(std::move(smp));
    }
  }
  return out;
}

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(q * static_cast<double>(v.size() - 1))];
}

int run(int argc, char** argv) {
  std::string train, judge;
  int every = 10;
  double horizon = 8.0;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--train")) train = argv[i + 1];
    else if (!std::strcmp(argv[i], "--judge")) judge = argv[i + 1];
    else if (!std::strcmp(argv[i], "--every")) every = std::stoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--horizon")) horizon = std::stod(argv[i + 1]);
    else throw std::invalid_argument(std::string("unknown option ") + argv[i]);
  }
  if (train.empty() || judge.empty() || every < 1) throw std::invalid_argument("usage: nn_copy --train DIR --judge DIR [--every K] [--horizon S]");
  const auto tr = sample_suite(train, every, horizon);
  const auto ju = sample_suite(judge, every, horizon);
  std::vector<double> nn, cv, still;
  for (const Sample& q : ju) {
    double best = INFINITY;
    const Sample* near = nullptr;
    for (const Sample& t : tr) {
      double d = 0.0;
      for (size_t i = 0; i < q.pooled.size(); ++i) {
        const double e = q.pooled[i] - t.pooled[i];
        d += e * e;
      }
      if (d < best) best = d, near = &t;
    }
    nn.push_back(scene::distance(near->endpoint, q.endpoint));
    cv.push_back(scene::distance({q.speed * horizon, 0.0}, q.endpoint));
    still.push_back(scene::norm(q.endpoint));
  }
  std::printf("%zu training frames (%s), %zu judged frames (%s), every %d iterations, horizon %.1f s\n", tr.size(), train.c_str(), ju.size(),
              judge.c_str(), every, horizon);
  std::printf("  %-34s %8s %8s %8s\n", "endpoint error (m)", "median", "p90", "mean");
  auto row = [&](const char* name, const std::vector<double>& v) {
    double mean = 0.0;
    for (double x : v) mean += x / static_cast<double>(v.size());
    std::printf("  %-34s %8.2f %8.2f %8.2f\n", name, quantile(v, 0.5), quantile(v, 0.9), mean);
  };
  row("nearest-neighbour copy", nn);
  row("constant velocity", cv);
  row("standing still", still);
  return 0;
}

}  // namespace
}  // namespace hoplan::bench

int main(int argc, char** argv) {
  try {
    return hoplan::bench::run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "nn_copy: %s\n", e.what());
    return 2;
  }
}
