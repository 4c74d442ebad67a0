#include "host/nn/resnet.h"

#include <cmath>
#include <stdexcept>

namespace hoplan::nn {
namespace {

int scaled(int channels, double width) { return std::max(1, static_cast<int>(std::lround(channels * width))); }

void add_bn(TensorShapes& t, const std::string& name, int c) {
  for (const char* p : {".weight", ".bias", ".running_mean", ".running_var"}) t[name + p] = {c};
}

}  // namespace

ResnetPlan resnet_plan(int depth) {
  switch (depth) {
    case 18: return {false, {2, 2, 2, 2}};
    case 34: return {false, {3, 4, 6, 3}};
    case 50: return {true, {3, 4, 6, 3}};
    default: throw std::invalid_argument("resnet: depth must be 18, 34 or 50, got " + std::to_string(depth));
  }
}

TensorShapes resnet_encoder_tensors(const EncoderConfig& cfg) {
  const ResnetPlan plan = resnet_plan(cfg.depth);
  if (!(cfg.width > 0) || cfg.in_channels < 1) throw std::invalid_argument("resnet: width must be > 0 and in_channels >= 1");
  TensorShapes t;
  const int stem = scaled(64, cfg.width);
  t["conv1.weight"] = {stem, cfg.in_channels, 7, 7};
  add_bn(t, "bn1", stem);
  int in = stem;
  const int expansion = plan.bottleneck ? 4 : 1;
  for (int stage = 0; stage < 4; ++stage) {
    const int planes = scaled(64 << stage, cfg.width);
    for (int b = 0; b < plan.blocks[stage]; ++b) {
      const std::string p = "layer" + std::to_string(stage + 1) + "." + std::to_string(b);
      const int out = planes * expansion;
      if (plan.bottleneck) {
        t[p + ".conv1.weight"] = {planes, in, 1, 1};
        add_bn(t, p + ".bn1", planes);
        t[p + ".conv2.weight"] = {planes, planes, 3, 3};
        add_bn(t, p + ".bn2", planes);
        t[p + ".conv3.weight"] = {out, planes, 1, 1};
        add_bn(t, p + ".bn3", out);
      } else {
        t[p + ".conv1.weight"] = {planes, in, 3, 3};
        add_bn(t, p + ".bn1", planes);
        t[p + ".conv2.weight"] = {planes, planes, 3, 3};
        add_bn(t, p + ".bn2", planes);
      }
      // torchvision adds a projection where the shape changes: first block of a stage
      // with stride 2 (stages 2-4) or a channel change (bottleneck stage 1).
      if (b == 0 && (stage > 0 || in != out)) {
        t[p + ".downsample.0.weight"] = {out, in, 1, 1};
        add_bn(t, p + ".downsample.1", out);
      }
      in = out;
    }
  }
  return t;
}

std::vector<int> resnet_stage_channels(const EncoderConfig& cfg) {
  const ResnetPlan plan = resnet_plan(cfg.depth);
  const int expansion = plan.bottleneck ? 4 : 1;
  std::vector<int> c{scaled(64, cfg.width)};
  for (int stage = 0; stage < 4; ++stage) c.push_back(scaled(64 << stage, cfg.width) * expansion);
  return c;
}

bool is_ignored_tensor(const std::string& name) {
  // torchvision's classifier (`fc`) is not part of the encoder: a ResNet's state_dict loads
  // with it in.
  if (name == "fc.weight" || name == "fc.bias") return true;
  const std::string suffix = ".num_batches_tracked";
  return name.size() >= suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
}

void fold_batchnorm(std::vector<float>& weight, std::vector<float>& bias, const std::vector<float>& gamma,
                    const std::vector<float>& beta, const std::vector<float>& mean, const std::vector<float>& var,
                    float eps) {
  const std::size_t out = gamma.size();
  if (out == 0 || beta.size() != out || mean.size() != out || var.size() != out || weight.size() % out != 0 ||
      (!bias.empty() && bias.size() != out)) {
    throw std::invalid_argument("fold_batchnorm: BatchNorm parameters must have one value per output channel");
  }
  const std::size_t per = weight.size() / out;
  if (bias.empty()) bias.assign(out, 0.0f);
  for (std::size_t o = 0; o < out; ++o) {
    if (!(var[o] >= 0.0f))
      throw std::invalid_argument("fold_batchnorm: running_var must be >= 0, channel " + std::to_string(o) + " is " + std::to_string(var[o]));
    // In double: the scale is applied to hundreds of weights, round it once.
    const double scale = static_cast<double>(gamma[o]) / std::sqrt(static_cast<double>(var[o]) + eps);
    for (std::size_t i = 0; i < per; ++i) weight[o * per + i] = static_cast<float>(weight[o * per + i] * scale);
    bias[o] = static_cast<float>((static_cast<double>(bias[o]) - mean[o]) * scale + beta[o]);
  }
}

}  // namespace hoplan::nn
