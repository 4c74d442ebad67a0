#pragma once
// The nearest-neighbour copy (issue 16's sanity row): at every step, find the training
// frame whose raster is nearest to the ego's and drive its expert's 8 s future, carried
// into the ego's frame. A learned planner that cannot beat it has learned nothing.
//
// Nearest: L2 over the raster's channels 1-4 (objects, road map, baselines, route), each
// mean-pooled kNnPool x kNnPool (224 px -> 28 x 28 cells of 4 m), plus the speed plane's
// share of that distance (it pools to a constant, so its term is cells * (dv)^2). The ego
// channel is the same box in every raster and adds nothing. This is bench/nn_copy's
// distance, computed without the two constant planes.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "host/features/raster_features.h"
#include "host/scene/geometry.h"
#include "host/sim/planner.h"

namespace hoplan::planners {

inline constexpr int kNnPool = 8;

// The pooled descriptor of a [6, rows, cols] raster: channels 1-4, each pooled
// kNnPool x kNnPool (rows and cols must be multiples of it), channel-major.
std::vector<float> nn_descriptor(const float* raster, int rows, int cols);

// The training frames of a cache's train split, as descriptors and expert futures.
class NnIndex {
 public:
  struct Entry {
    std::string scenario_token;
    int iteration = 0;
    float speed_value = 0;               // the speed channel's value
    std::vector<scene::Pose> expert;     // T rear-axle poses at 0.5 s, ego frame at t0
  };
  struct Match {
    std::size_t index = 0;
    double distance2 = 0;  // squared L2, as defined above
  };

  // Reads every `stride`-th frame of the train split (in id order) and rasterizes it.
  // Throws std::invalid_argument naming the cache when it has no train frames.
  static NnIndex build(const std::string& cache_path, int stride = 1);
  // One index per (path, stride) for the whole process: workers share it.
  static std::shared_ptr<const NnIndex> shared(const std::string& cache_path, int stride = 1);

  Match nearest(const std::vector<float>& descriptor, float speed_value) const;
  const Entry& entry(std::size_t i) const { return entries_[i]; }
  std::size_t size() const { return entries_.size(); }
  std::size_t dims() const { return dims_; }

 private:
  std::size_t dims_ = 0;
  std::vector<float> descriptors_;  // [size, dims]
  std::vector<float> norms2_;       // |descriptor|^2 per entry
  std::vector<Entry> entries_;
};

struct NnCopyConfig {
  std::string cache;  // the training cache (hoplan cache): the frames copied from
  int stride = 1;     // every stride-th train frame
};

// KEY=VALUE options of `--planner nn_copy`: cache=PATH, stride=K.
NnCopyConfig nn_copy_config(const std::vector<std::string>& options);

std::unique_ptr<sim::Planner> make_nn_copy(const NnCopyConfig& config);

}  // namespace hoplan::planners
