#pragma once
// The training loader: worker threads that read frames from the cache, perturb them,
// rasterize the input and build the targets, a few batches ahead of the training step.
// What a batch holds depends only on its plan (frame ids and per-sample seeds), never on
// thread timing, so a run is reproducible and resumable.
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "host/features/training_sample.h"

namespace hoplan::train {

struct SamplePlan {
  std::int64_t frame_id = 0;
  std::uint64_t seed = 0;  // the sample's perturbation draw
  bool perturb = false;
};

struct Batch {
  int size = 0;
  // [B, ...] as features::TrainingSample, except the heatmap: [B, H, W, T] (channels-last)
  std::vector<float> raster, trajectory, heatmap, occupancy;
  int perturbed = 0;  // samples whose perturbation was applied (not refused as infeasible)
};

// One sample: read, perturb when planned (and feasible), build. Exposed for tests.
void build_planned_sample(const class Cache& cache, features::SampleBuilder& builder, const SamplePlan& plan,
                          features::TrainingSample& out, bool& perturbed);

class Loader {
 public:
  // Batches are built in the order given; `ahead` bounds how many wait ready.
  Loader(std::string cache_path, std::vector<std::vector<SamplePlan>> batches, int workers, int ahead = 2);
  ~Loader();
  Loader(const Loader&) = delete;
  // The next batch in plan order (blocks until built); rethrows a worker's error.
  Batch next();
  std::size_t size() const { return plans_.size(); }

 private:
  void work();
  std::string path_;
  std::vector<std::vector<SamplePlan>> plans_;
  int ahead_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::size_t next_job_ = 0, next_out_ = 0;
  std::map<std::size_t, Batch> ready_;
  std::string error_;
  bool stop_ = false;
  std::vector<std::thread> threads_;
};

}  // namespace hoplan::train
