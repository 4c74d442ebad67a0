#pragma once
// The hoplan network written with libtorch's functional ops from the same weight map
// (BatchNorm unfolded, eval mode): the reference for tests/host/test_network_libtorch.cpp
// and the peer of bench/bench_network.cpp, which runs it with tensors made once, NCHW or
// channels-last input, BatchNorm as is or folded into the convolutions
// (folded_torch_weights), and takes the fastest. Test and benchmark code only.
#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "host/nn/network.h"

namespace hoplan::nn {

using Weights = std::map<std::string, FloatArray>;
using TorchWeights = std::map<std::string, torch::Tensor>;

// ||ours - theirs|| / ||theirs|| over every element.
inline double relative_l2(const Tensor& ours, const torch::Tensor& theirs_in) {
  const torch::Tensor theirs = theirs_in.contiguous();
  if (static_cast<std::size_t>(theirs.numel()) != ours.size()) return INFINITY;
  double num = 0, den = 0;
  const float* t = theirs.data_ptr<float>();
  for (std::size_t i = 0; i < ours.size(); ++i) {
    const double d = static_cast<double>(ours.data()[i]) - t[i];
    num += d * d;
    den += static_cast<double>(t[i]) * t[i];
  }
  return std::sqrt(num / std::max(den, 1e-30));
}

inline torch::Tensor to_torch(const FloatArray& a) {
  return torch::from_blob(const_cast<float*>(a.data.data()), a.shape).clone();
}

inline TorchWeights torch_weights(const Weights& w) {
  TorchWeights t;
  for (const auto& [name, a] : w) t.emplace(name, to_torch(a));
  return t;
}

// Every conv + BatchNorm pair as one convolution with a bias (what torch.jit.freeze or
// fuse_modules would give a PyTorch user); the neck and heads are as they are.
inline TorchWeights folded_torch_weights(const Weights& w) {
  TorchWeights t;
  for (const auto& [name, a] : w) {
    const bool bn = name.find("running_") != std::string::npos ||
                    (w.count(name.substr(0, name.rfind('.')) + ".running_mean") > 0);
    if (bn) continue;
    t.emplace(name, to_torch(a));
  }
  for (const auto& [name, a] : w) {
    const std::string suffix = ".running_mean";
    if (name.size() < suffix.size() || name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0) continue;
    const std::string bn = name.substr(0, name.size() - suffix.size());
    // bnN pairs with convN; downsample.1 with downsample.0.
    std::string conv = bn;
    if (conv.size() > 2 && conv.compare(conv.size() - 2, 2, ".1") == 0) conv = conv.substr(0, conv.size() - 1) + "0";
    else conv.replace(conv.rfind("bn"), 2, "conv");
    std::vector<float> weight = w.at(conv + ".weight").data, bias;
    fold_batchnorm(weight, bias, w.at(bn + ".weight").data, w.at(bn + ".bias").data, w.at(bn + ".running_mean").data,
                   w.at(bn + ".running_var").data);
    FloatArray fw{w.at(conv + ".weight").shape, weight}, fb{{static_cast<std::int64_t>(bias.size())}, bias};
    t[conv + ".weight"] = to_torch(fw);
    t[conv + ".bias"] = to_torch(fb);
    t[conv + ".folded"] = torch::empty({0});  // marks the pair as folded
  }
  return t;
}

inline const torch::Tensor& T(const TorchWeights& w, const std::string& name) {
  auto it = w.find(name);
  if (it == w.end()) throw std::out_of_range("no tensor " + name);
  return it->second;
}

struct TorchOutputs {
  torch::Tensor trajectory, heatmap, occupancy;
  std::vector<torch::Tensor> features;
};

inline torch::Tensor conv_bn(const TorchWeights& w, const torch::Tensor& x, const std::string& conv, const std::string& bn,
                      int stride, int pad) {
  if (w.count(conv + ".folded")) return torch::conv2d(x, T(w, conv + ".weight"), T(w, conv + ".bias"), stride, pad);
  auto y = torch::conv2d(x, T(w, conv + ".weight"), {}, stride, pad);
  return torch::batch_norm(y, T(w, bn + ".weight"), T(w, bn + ".bias"), T(w, bn + ".running_mean"),
                           T(w, bn + ".running_var"), false, 0.1, 1e-5, false);
}

inline torch::Tensor up(const torch::Tensor& x) {
  return torch::upsample_bilinear2d(x, {2 * x.size(2), 2 * x.size(3)}, false);
}

inline TorchOutputs torch_forward(const NetworkConfig& c, const TorchWeights& w, const torch::Tensor& input) {
  torch::NoGradGuard no_grad;
  TorchOutputs o;
  auto x = torch::relu(conv_bn(w, input, "conv1", "bn1", 2, 3));
  o.features.push_back(x);
  x = torch::max_pool2d(x, 3, 2, 1);
  const ResnetPlan plan = resnet_plan(c.encoder.depth);
  for (int s = 0; s < 4; ++s) {
    for (int b = 0; b < plan.blocks[s]; ++b) {
      const std::string p = "layer" + std::to_string(s + 1) + "." + std::to_string(b);
      const int stride = (b == 0 && s > 0) ? 2 : 1;
      torch::Tensor identity = w.count(p + ".downsample.0.weight")
                                   ? conv_bn(w, x, p + ".downsample.0", p + ".downsample.1", stride, 0)
                                   : x;
      torch::Tensor y;
      if (plan.bottleneck) {
        y = torch::relu(conv_bn(w, x, p + ".conv1", p + ".bn1", 1, 0));
        y = torch::relu(conv_bn(w, y, p + ".conv2", p + ".bn2", stride, 1));
        y = conv_bn(w, y, p + ".conv3", p + ".bn3", 1, 0);
      } else {
        y = torch::relu(conv_bn(w, x, p + ".conv1", p + ".bn1", stride, 1));
        y = conv_bn(w, y, p + ".conv2", p + ".bn2", 1, 1);
      }
      x = torch::relu(y + identity);
    }
    o.features.push_back(x);
  }
  auto conv = [&](const torch::Tensor& in, const std::string& name, int pad) {
    return torch::conv2d(in, T(w, name + ".weight"), T(w, name + ".bias"), 1, pad);
  };
  std::vector<torch::Tensor> lat;
  for (int i = 0; i < 5; ++i) lat.push_back(torch::relu(conv(o.features[static_cast<std::size_t>(i)], "neck.lateral" + std::to_string(i + 1), 0)));
  torch::Tensor level = lat[4];
  for (int i = 3; i >= 0; --i) {
    level = torch::relu(conv(torch::cat({up(level), lat[static_cast<std::size_t>(i)]}, 1), "neck.fuse" + std::to_string(i + 1), 1));
  }
  auto full = torch::relu(conv(up(level), "neck.full", 1));
  auto heat = torch::relu(conv(up(full), "neck.heat", 1));
  o.occupancy = torch::sigmoid(conv(full, "head.occupancy", 0));
  o.heatmap = torch::sigmoid(conv(heat, "head.heatmap", 0));
  auto g = o.features[4].mean({2, 3});
  auto h = torch::relu(torch::linear(g, T(w, "head.trajectory.fc1.weight"), T(w, "head.trajectory.fc1.bias")));
  o.trajectory = torch::linear(h, T(w, "head.trajectory.fc2.weight"), T(w, "head.trajectory.fc2.bias"));
  return o;
}

}  // namespace hoplan::nn
