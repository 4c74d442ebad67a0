#include "host/train/loader.h"

#include <algorithm>
#include <random>

#include "host/train/cache.h"

namespace hoplan::train {

void build_planned_sample(const Cache& cache, features::SampleBuilder& builder, const SamplePlan& plan,
                          features::TrainingSample& out, bool& perturbed) {
  const features::TrainingFrame f = cache.read(plan.frame_id);
  perturbed = false;
  if (plan.perturb) {
    std::mt19937_64 rng(plan.seed);
    if (auto p = features::perturb(f, features::draw_perturbation(rng))) {
      builder.build(*p, out);
      perturbed = true;
      return;
    }
  }
  builder.build(f, out);
}

Loader::Loader(std::string cache_path, std::vector<std::vector<SamplePlan>> batches, int workers, int ahead)
    : path_(std::move(cache_path)), plans_(std::move(batches)), ahead_(std::max(1, ahead)) {
  for (int i = 0; i < std::max(1, workers); ++i) threads_.emplace_back([this] { work(); });
}

Loader::~Loader() {
  {
    std::lock_guard lock(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  for (auto& t : threads_) t.join();
}

void Loader::work() {
  try {
    const Cache cache(path_);
    features::SampleBuilder builder;
    features::TrainingSample s;
    for (;;) {
      std::size_t job;
      {
        std::unique_lock lock(mu_);
        cv_.wait(lock, [&] { return stop_ || next_job_ >= plans_.size() || next_job_ < next_out_ + static_cast<std::size_t>(ahead_); });
        if (stop_ || next_job_ >= plans_.size()) return;
        job = next_job_++;
      }
      const auto& plan = plans_[job];
      Batch b;
      b.size = static_cast<int>(plan.size());
      for (std::size_t i = 0; i < plan.size(); ++i) {
        bool perturbed = false;
        build_planned_sample(cache, builder, plan[i], s, perturbed);
        b.perturbed += perturbed ? 1 : 0;
        if (i == 0) {
          b.raster.reserve(plan.size() * s.raster.size());
          b.trajectory.reserve(plan.size() * s.trajectory.size());
          b.heatmap.reserve(plan.size() * s.heatmap.size());
          b.occupancy.reserve(plan.size() * s.occupancy.size());
        }
        b.raster.insert(b.raster.end(), s.raster.begin(), s.raster.end());
        b.trajectory.insert(b.trajectory.end(), s.trajectory.begin(), s.trajectory.end());
        // The heatmap target channels-last ([H, W, T] per sample), the layout of the
        // network's logits, so the loss reads both in one linear pass.
        const std::size_t steps = s.trajectory.size() / 3, hw = s.heatmap.size() / std::max<std::size_t>(steps, 1);
        const std::size_t at = b.heatmap.size();
        b.heatmap.resize(at + s.heatmap.size());
        float* dst = b.heatmap.data() + at;
        for (std::size_t t = 0; t < steps; ++t)
          for (std::size_t k = 0; k < hw; ++k) dst[k * steps + t] = s.heatmap[t * hw + k];
        b.occupancy.insert(b.occupancy.end(), s.occupancy.begin(), s.occupancy.end());
      }
      {
        std::lock_guard lock(mu_);
        ready_.emplace(job, std::move(b));
      }
      cv_.notify_all();
    }
  } catch (const std::exception& e) {
    {
      std::lock_guard lock(mu_);
      if (error_.empty()) error_ = e.what();
    }
    cv_.notify_all();
  }
}

Batch Loader::next() {
  std::unique_lock lock(mu_);
  if (next_out_ >= plans_.size()) throw std::out_of_range("loader: no batches left");
  cv_.wait(lock, [&] { return !error_.empty() || ready_.count(next_out_) > 0; });
  if (!error_.empty()) throw std::runtime_error("loader: " + error_);
  Batch b = std::move(ready_.at(next_out_));
  ready_.erase(next_out_);
  ++next_out_;
  lock.unlock();
  cv_.notify_all();
  return b;
}

}  // namespace hoplan::train
