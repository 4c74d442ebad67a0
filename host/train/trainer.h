#pragma once
// The training run (paper §4; docs/training.md): Adam with weight decay and a
// multi-step schedule over the cache's train split, validation per epoch, a CSV row per
// step, PNG loss curves, atomic checkpoints (model, optimizer, position) every few
// minutes and at the end, and an exported model.safetensors that `hoplan infer` loads.
// Deterministic for a seed on one thread; `resume` continues exactly where a checkpoint
// left off. Data-parallel over c10d when RANK / WORLD_SIZE / MASTER_ADDR / MASTER_PORT
// are set (Gloo on the CPU): each rank builds its slice of every batch, gradients and
// BatchNorm statistics are averaged across ranks.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "host/train/model.h"

namespace hoplan::train {

class TrainError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct TrainOptions {
  std::string cache;
  std::string out_dir;
  std::string preset = "hoplan-r18-small";
  int epochs = 20;
  int batch = 32;  // global: split across ranks
  double lr = 2e-4, weight_decay = 5e-4;
  std::vector<double> milestones = {0.7, 0.9};  // fractions of the epochs where lr *= gamma
  double gamma = 0.1;
  double perturb_probability = 0.5;
  LossWeights losses;
  std::uint64_t seed = 0;
  int loader_workers = 2;
  int threads = 0;  // torch intra-op threads (0: torch's default)
  double checkpoint_minutes = 10.0;
  int val_frames = 512;      // validation frames per epoch (the first of the val split)
  std::int64_t max_steps = 0;  // stop after this many steps in all (0: run the epochs)
  std::int64_t train_frames = 0;  // use only the first N train frames (0: all; tests)
  bool resume = false;
  bool overwrite = false;
  bool quiet = false;
};

struct TrainResult {
  std::int64_t steps = 0;  // global steps done in all
  double last_loss = 0, first_loss = 0;
  double samples_per_s = 0;
  int rank = 0, world = 1;
};

// Runs (or resumes) training. Throws TrainError with one clear message on a bad cache,
// options or checkpoint; nothing half-written (files are replaced atomically).
TrainResult run_training(const TrainOptions& options);

// A trained model on the cache's val split (unperturbed): mean losses, and how close
// the heatmap's peak and the trajectory head come to the expert at 1, 3 and 8 s.
struct Evaluation {
  std::int64_t frames = 0;
  double loss = 0, imitation = 0, heatmap = 0, occupancy = 0;
  double peak_within_1m_at_1s = 0, peak_within_3m_at_3s = 0;  // fractions of frames
  double peak_median_error_m[3] = {0, 0, 0};        // at 1, 3, 8 s
  double trajectory_median_error_m[3] = {0, 0, 0};  // at 1, 3, 8 s
};
Evaluation evaluate_model(const std::string& cache, const std::string& weights, const std::string& preset, int max_frames,
                          int workers = 2);

// The multi-step schedule: lr for `epoch` (0-based).
double scheduled_lr(const TrainOptions& o, int epoch);

// Loss curves (train per step, smoothed; val per epoch) as a PNG.
void write_loss_curves(const std::string& train_csv, const std::string& val_csv, const std::string& png);

}  // namespace hoplan::train
