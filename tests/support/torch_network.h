#pragma once
// The hoplan network written with libtorch's functional ops from the same weight map
// (BatchNorm unfolded, eval mode): the reference for tests/host/test_network_libtorch.cpp
// and the peer of bench/bench_network.cpp. Test and benchmark code only.
#include <torch/torch.h>

#include <map>
#include <string>
#include <vector>

#include "host/nn/network.h"

namespace hoplan::nn {

using Weights = std::map<std::string, FloatArray>;

inline torch::Tensor T(const Weights& w, const std::string& name) {
  const FloatArray& a = w.at(name);
  return torch::from_blob(const_cast<float*>(a.data.data()), a.shape).clone();
}

struct TorchOutputs {
  torch::Tensor trajectory, heatmap, occupancy;
  std::vector<torch::Tensor> features;
};

inline torch::Tensor conv_bn(const Weights& w, const torch::Tensor& x, const std::string& conv, const std::string& bn,
                      int stride, int pad) {
  auto y = torch::conv2d(x, T(w, conv + ".weight"), {}, stride, pad);
  return torch::batch_norm(y, T(w, bn + ".weight"), T(w, bn + ".bias"), T(w, bn + ".running_mean"),
                           T(w, bn + ".running_var"), false, 0.1, 1e-5, false);
}

inline torch::Tensor up(const torch::Tensor& x) {
  return torch::upsample_bilinear2d(x, {2 * x.size(2), 2 * x.size(3)}, false);
}

inline TorchOutputs torch_forward(const NetworkConfig& c, const Weights& w, const torch::Tensor& input) {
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
