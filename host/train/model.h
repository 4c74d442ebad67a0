#pragma once
// The hoplan network in libtorch for training (paper §3.6, §4): the same graph as
// host/nn/network.h, over named tensors with exactly the names and shapes of
// nn::network_tensors(config), BatchNorm trained as usual (batch statistics, running
// averages), folded only when hoplan loads the exported file.
//
// Heads return logits (the losses take log-sigmoids for stability); eval_forward applies
// the sigmoids as the runtime does. The trajectory head is trained in scaled units
// (kTrajectoryScale: metres / 10, radians / 1): Adam moves a weight by about the
// learning rate a step, so metres-sized outputs would take 10^5 steps to reach; export
// folds the scale into fc2, so the file's trajectory is in metres and radians.
#include <torch/torch.h>

#include <map>
#include <string>

#include "host/nn/network.h"

namespace hoplan::train {

inline constexpr float kTrajectoryScaleXY = 10.0f;
inline constexpr float kTrajectoryScaleHeading = 1.0f;

// Data-parallel BatchNorm: `mean` is the cross-rank mean of a tensor, differentiable
// (its backward is the cross-rank mean of the gradient); ranks hold equal batches.
struct BatchSync {
  std::function<torch::Tensor(const torch::Tensor&)> mean;
  int world = 1;
};

struct Outputs {
  torch::Tensor trajectory;  // [B, T * 3], metres and radians
  torch::Tensor heatmap;     // [B, T, 2H, 2W] logits
  torch::Tensor occupancy;   // [B, T, H, W] logits
};

class Model {
 public:
  // Training initialisation, deterministic per seed (independent of torch's RNG):
  // He-normal convolutions, BatchNorm gamma 1 (0 on each block's last, so blocks start
  // as identities), heads' biases at a low prior (heatmap 1e-2, occupancy 2e-2).
  Model(const nn::NetworkConfig& config, std::uint32_t seed);
  // From a weights map (an exported file); the trajectory scale is unfolded.
  Model(const nn::NetworkConfig& config, const std::map<std::string, nn::FloatArray>& weights);

  Outputs forward(const torch::Tensor& input, bool training, const BatchSync* sync = nullptr);
  // As the runtime computes it: eval BatchNorm, sigmoids on heatmap and occupancy.
  Outputs eval_forward(const torch::Tensor& input);

  const nn::NetworkConfig& config() const { return config_; }
  std::vector<torch::Tensor> parameters() const;  // in name order
  std::map<std::string, torch::Tensor>& params() { return params_; }
  std::map<std::string, torch::Tensor>& buffers() { return buffers_; }
  // Every tensor of network_tensors as float32 host arrays, trajectory scale folded.
  std::map<std::string, nn::FloatArray> export_weights() const;

 private:
  torch::Tensor bn(const torch::Tensor& x, const std::string& name, bool training, const BatchSync* sync);
  const torch::Tensor& P(const std::string& name) const;
  nn::NetworkConfig config_;
  std::map<std::string, torch::Tensor> params_, buffers_;
  torch::Tensor trajectory_scale_;  // [T * 3]
};

// The losses of eq. 6-9 (each averaged over the batch).
struct LossWeights {
  double imitation = 1.0, heatmap = 1.0, occupancy = 100.0;  // lambda_imi, lambda_hm, lambda_occ
  double imitation_alpha = -2.0;  // eq. 6's alpha: weights exp(t / (alpha T)), 0.97 down to 0.61
  double focal_alpha = 2.0, focal_beta = 4.0;
};

// L_imi = sum_t exp(t / (alpha T)) |tau^_t - tau~_t|_1, t = 1..T, over (x, y, heading).
torch::Tensor imitation_loss(const torch::Tensor& pred, const torch::Tensor& target, double alpha);
// L_hm = sum_t H(H^_t, H~_t): CenterNet's penalty-reduced focal loss per step, normalised
// by that step's positives (pixels whose target is exactly 1; at least 1).
torch::Tensor heatmap_loss(const torch::Tensor& logits, const torch::Tensor& target, double alpha, double beta);
// L_occ = sum_t B(O^_t, O~_t): binary cross-entropy, averaged over each step's pixels.
torch::Tensor occupancy_loss(const torch::Tensor& logits, const torch::Tensor& target);

struct Losses {
  torch::Tensor total, imitation, heatmap, occupancy;
};
Losses compute_losses(const Outputs& out, const torch::Tensor& trajectory, const torch::Tensor& heatmap,
                      const torch::Tensor& occupancy, const LossWeights& w);

}  // namespace hoplan::train
