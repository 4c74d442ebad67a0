#include "host/planners/nn_copy.h"

#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "host/features/channels.h"
#include "host/features/training_sample.h"
#include "host/planners/hoplan_planner.h"
#include "host/train/cache.h"

namespace hoplan::planners {

namespace {

constexpr int kFirstChannel = features::kChannelAgents;
constexpr int kLastChannel = features::kChannelRoute;
constexpr int kPooledChannels = kLastChannel - kFirstChannel + 1;

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// The speed plane's weight in the pooled distance: one term per pooled cell.
double speed_weight() {
  const kernels::GridSpec& g = kernels::kRasterGrid;
  return static_cast<double>(g.rows / kNnPool) * static_cast<double>(g.cols / kNnPool);
}

}  // namespace

std::vector<float> nn_descriptor(const float* raster, int rows, int cols) {
  if (rows % kNnPool != 0 || cols % kNnPool != 0)
    throw std::invalid_argument("nn_descriptor: a " + std::to_string(rows) + " x " + std::to_string(cols) + " raster does not pool by " +
                                std::to_string(kNnPool));
  const int pr = rows / kNnPool, pc = cols / kNnPool;
  const float scale = 1.0f / static_cast<float>(kNnPool * kNnPool);
  std::vector<float> out(static_cast<std::size_t>(kPooledChannels * pr * pc), 0.0f);
  const std::size_t plane = static_cast<std::size_t>(rows) * static_cast<std::size_t>(cols);
  for (int c = 0; c < kPooledChannels; ++c) {
    const float* src = raster + static_cast<std::size_t>(kFirstChannel + c) * plane;
    float* dst = out.data() + static_cast<std::size_t>(c * pr * pc);
    for (int y = 0; y < rows; ++y)
      for (int x = 0; x < cols; ++x) dst[(y / kNnPool) * pc + x / kNnPool] += src[static_cast<std::size_t>(y) * cols + x] * scale;
  }
  return out;
}

NnIndex NnIndex::build(const std::string& cache_path, int stride) {
  if (stride < 1) throw std::invalid_argument("nn_copy: stride must be >= 1 (got " + std::to_string(stride) + ")");
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<train::FrameInfo> frames;
  {
    const train::Cache cache(cache_path);
    const auto all = cache.frames("train");
    for (std::size_t i = 0; i < all.size(); i += static_cast<std::size_t>(stride)) frames.push_back(all[i]);
  }
  if (frames.empty()) throw std::invalid_argument(cache_path + ": the cache has no train frames to copy from");
  std::fprintf(stderr, "nn_copy: indexing %zu train frames of %s\n", frames.size(), cache_path.c_str());

  NnIndex index;
  const kernels::GridSpec& g = kernels::kRasterGrid;
  index.dims_ = static_cast<std::size_t>(kPooledChannels * (g.rows / kNnPool) * (g.cols / kNnPool));
  index.descriptors_.assign(frames.size() * index.dims_, 0.0f);
  index.norms2_.assign(frames.size(), 0.0f);
  index.entries_.resize(frames.size());
  // Each thread its own cache handle and raster buffers (SQLite handles are not shared).
  const unsigned threads = std::max(1u, std::min(8u, std::thread::hardware_concurrency()));
  std::vector<std::thread> pool;
  std::mutex error_mutex;
  std::string error;
  for (unsigned w = 0; w < threads; ++w) {
    pool.emplace_back([&, w] {
      try {
        const train::Cache cache(cache_path);
        features::SampleBuilder builder;
        std::vector<float> raster;
        for (std::size_t i = w; i < frames.size(); i += threads) {
          const features::TrainingFrame f = cache.read(frames[i].id);
          builder.build_input(f, raster);
          const std::vector<float> d = nn_descriptor(raster.data(), g.rows, g.cols);
          std::copy(d.begin(), d.end(), index.descriptors_.begin() + static_cast<std::ptrdiff_t>(i * index.dims_));
          double n2 = 0;
          for (float v : d) n2 += static_cast<double>(v) * v;
          index.norms2_[i] = static_cast<float>(n2);
          index.entries_[i] = {f.scenario_token, f.iteration, features::speed_value(f.speed), f.expert};
        }
      } catch (const std::exception& e) {
        const std::lock_guard lock(error_mutex);
        if (error.empty()) error = e.what();
      }
    });
  }
  for (auto& t : pool) t.join();
  if (!error.empty()) throw std::runtime_error(cache_path + ": " + error);
  std::fprintf(stderr, "nn_copy: %zu frames indexed in %.1f s (%.0f MB)\n", frames.size(), seconds_since(t0),
               static_cast<double>(index.descriptors_.size() * sizeof(float)) / 1e6);
  return index;
}

std::shared_ptr<const NnIndex> NnIndex::shared(const std::string& cache_path, int stride) {
  static std::mutex mutex;
  static std::map<std::pair<std::string, int>, std::weak_ptr<const NnIndex>> indexes;
  const std::lock_guard lock(mutex);
  auto& slot = indexes[{cache_path, stride}];
  if (auto existing = slot.lock()) return existing;
  auto made = std::make_shared<const NnIndex>(build(cache_path, stride));
  slot = made;
  return made;
}

NnIndex::Match NnIndex::nearest(const std::vector<float>& descriptor, float speed_value) const {
  if (descriptor.size() != dims_)
    throw std::invalid_argument("nn_copy: a descriptor of " + std::to_string(descriptor.size()) + " values, the index has " +
                                std::to_string(dims_));
  using RowMajor = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const Eigen::Map<const RowMajor> d(descriptors_.data(), static_cast<Eigen::Index>(entries_.size()), static_cast<Eigen::Index>(dims_));
  const Eigen::Map<const Eigen::VectorXf> q(descriptor.data(), static_cast<Eigen::Index>(dims_));
  const Eigen::VectorXf dots = d * q;
  const double q2 = static_cast<double>(q.squaredNorm()), w = speed_weight();
  Match best{0, std::numeric_limits<double>::infinity()};
  for (std::size_t i = 0; i < entries_.size(); ++i) {
    const double dv = static_cast<double>(entries_[i].speed_value) - speed_value;
    const double d2 = std::max(0.0, static_cast<double>(norms2_[i]) - 2.0 * dots[static_cast<Eigen::Index>(i)] + q2) + w * dv * dv;
    if (d2 < best.distance2) best = {i, d2};
  }
  return best;
}

NnCopyConfig nn_copy_config(const std::vector<std::string>& options) {
  NnCopyConfig c;
  for (const std::string& o : options) {
    const auto eq = o.find('=');
    const std::string key = o.substr(0, eq), value = eq == std::string::npos ? "" : o.substr(eq + 1);
    if (eq == std::string::npos || value.empty())
      throw std::invalid_argument("nn_copy: --planner-option '" + o + "' is not KEY=VALUE (cache=PATH, stride=K)");
    if (key == "cache") {
      c.cache = value;
    } else if (key == "stride") {
      std::size_t used = 0;
      int k = 0;
      try {
        k = std::stoi(value, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != value.size() || k < 1) throw std::invalid_argument("nn_copy: stride must be an integer >= 1 (got '" + value + "')");
      c.stride = k;
    } else {
      throw std::invalid_argument("nn_copy: unknown --planner-option '" + key + "' (cache=PATH, stride=K)");
    }
  }
  if (c.cache.empty()) throw std::invalid_argument("nn_copy needs the training cache it copies from: --planner-option cache=PATH");
  return c;
}

namespace {

class NnCopyPlanner : public sim::Planner {
 public:
  explicit NnCopyPlanner(std::shared_ptr<const NnIndex> index) : index_(std::move(index)), features_(ops::ComputeDevice{}) {}
  std::string name() const override { return "nn_copy"; }
  void initialize(const sim::PlannerInitialization& init) override {
    if (!init.map) throw std::invalid_argument("nn_copy: initialized without a map");
    init_ = init;
  }
  sim::Trajectory compute_trajectory(const sim::PlannerInput& in) override {
    report_.clear();
    auto t = std::chrono::steady_clock::now();
    const features::FeatureInput fin = history_feature_input(in, init_.route_roadblock_ids, frames_);
    features_.build(*init_.map, fin, raster_);
    const kernels::GridSpec& g = kernels::kRasterGrid;
    const std::vector<float> d = nn_descriptor(raster_.data(), g.rows, g.cols);
    report_.stage_seconds.emplace_back("features", seconds_since(t));
    t = std::chrono::steady_clock::now();
    const NnIndex::Match m = index_->nearest(d, features::speed_value(fin));
    report_.stage_seconds.emplace_back("nearest", seconds_since(t));
    // The copied expert, from the ego's pose now.
    const scene::Pose& ego = in.ego().rear_axle;
    std::vector<sim::TrajectoryPoint> pts{{in.time_us, ego}};
    const auto& expert = index_->entry(m.index).expert;
    for (std::size_t k = 0; k < expert.size(); ++k) {
      const scene::Point p = scene::to_global(ego, expert[k].point());
      pts.push_back({in.time_us + static_cast<std::int64_t>(std::llround(features::kTargetStepS * 1e6 * static_cast<double>(k + 1))),
                     {p.x, p.y, scene::wrap_angle(ego.heading + expert[k].heading)}});
    }
    return sim::Trajectory(std::move(pts));
  }
  const sim::PlannerStepReport* last_step_report() const override { return &report_; }

 private:
  std::shared_ptr<const NnIndex> index_;
  features::FeatureBuilder features_;
  sim::PlannerInitialization init_;
  std::vector<scene::Frame> frames_;
  Tensor raster_;
  sim::PlannerStepReport report_;
};

}  // namespace

std::unique_ptr<sim::Planner> make_nn_copy(const NnCopyConfig& config) {
  return std::make_unique<NnCopyPlanner>(NnIndex::shared(config.cache, config.stride));
}

}  // namespace hoplan::planners
