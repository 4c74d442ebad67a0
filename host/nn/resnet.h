#pragma once
// The encoder's weights as torchvision names them, so PyTorch users can export a
// torchvision ResNet (with a 6-channel conv1) straight into hoplan, and BatchNorm
// folding. The naming scheme is documented in docs/weights.md.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "host/nn/safetensors.h"

namespace hoplan::nn {

struct EncoderConfig {
  int depth = 50;          // 18, 34 or 50
  double width = 1.0;      // channel multiplier (64 * width at the stem)
  int in_channels = 6;     // the raster's channels
};

using TensorShapes = std::map<std::string, std::vector<std::int64_t>>;

// Every parameter and BatchNorm buffer of the encoder (conv1 ... layer4), no `fc`:
// "<prefix>.weight" [out, in, k, k] for convolutions, "<bn>.weight|bias|running_mean|
// running_var" [C] for BatchNorms. Throws std::invalid_argument for an unknown depth.
TensorShapes resnet_encoder_tensors(const EncoderConfig& config);

// Blocks per stage (layer1..layer4) and whether they are bottlenecks: the one place
// this fact lives (18: 2 2 2 2 basic; 34: 3 4 6 3 basic; 50: 3 4 6 3 bottleneck).
struct ResnetPlan {
  bool bottleneck;
  int blocks[4];
};
ResnetPlan resnet_plan(int depth);  // throws std::invalid_argument for another depth

// Channels of C1..C5 (e.g. 64, 256, 512, 1024, 2048 for ResNet-50 at width 1).
std::vector<int> resnet_stage_channels(const EncoderConfig& config);

// Tensors of a torchvision state_dict that hoplan does not use: "*.num_batches_tracked"
// and the classifier "fc.weight" / "fc.bias".
bool is_ignored_tensor(const std::string& name);

// Folds y = gamma * (conv(x) + b - mean) / sqrt(var + eps) + beta into the convolution:
// weight [O, ...] scaled per output channel, bias returned (b may be empty).
void fold_batchnorm(std::vector<float>& weight, std::vector<float>& bias, const std::vector<float>& gamma,
                    const std::vector<float>& beta, const std::vector<float>& mean, const std::vector<float>& var,
                    float eps = 1e-5f);

}  // namespace hoplan::nn
