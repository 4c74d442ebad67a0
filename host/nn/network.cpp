#include "host/nn/network.h"

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <stdexcept>

namespace hoplan::nn {
namespace {

std::vector<std::int64_t> conv_shape(int out, int in, int k) { return {out, in, k, k}; }

}  // namespace

std::string shipped_weights(const std::string& preset) {
  const char* env = std::getenv("HOPLAN_MODELS");
  const std::string dir = env && *env ? env : HOPLAN_MODELS_DIR;
  const std::string path = dir + "/" + preset + ".safetensors";
  if (!std::filesystem::exists(path))
    throw std::invalid_argument("no trained " + preset + " ships with this hoplan (" + path +
                                " is missing): give --weights W.safetensors or --random-weights SEED");
  return path;
}

NetworkConfig network_preset(const std::string& name) {
  NetworkConfig c;
  if (name == "hoplan-r50") return c;
  if (name == "hoplan-r18-small") {
    c.encoder = {18, 0.5, 6};
    c.neck = {16, 24, 32, 48, 64};
    c.neck_full = 16;
    c.neck_heatmap = 8;
    c.trajectory_hidden = 64;
    return c;
  }
  throw std::invalid_argument("network preset '" + name + "' is not one of hoplan-r50, hoplan-r18-small");
}

TensorShapes network_tensors(const NetworkConfig& c) {
  TensorShapes t = resnet_encoder_tensors(c.encoder);
  const std::vector<int> ch = resnet_stage_channels(c.encoder);
  if (c.neck.size() != 5) throw std::invalid_argument("network: neck needs 5 channel counts (C1..C5)");
  for (int i = 0; i < 5; ++i) {
    const std::string p = "neck.lateral" + std::to_string(i + 1);
    t[p + ".weight"] = conv_shape(c.neck[static_cast<std::size_t>(i)], ch[static_cast<std::size_t>(i)], 1);
    t[p + ".bias"] = {c.neck[static_cast<std::size_t>(i)]};
  }
  for (int i = 0; i < 4; ++i) {  // fuse_i merges level i + 1 (upsampled) with lateral i
    const std::string p = "neck.fuse" + std::to_string(i + 1);
    const int out = c.neck[static_cast<std::size_t>(i)];
    t[p + ".weight"] = conv_shape(out, c.neck[static_cast<std::size_t>(i + 1)] + out, 3);
    t[p + ".bias"] = {out};
  }
  t["neck.full.weight"] = conv_shape(c.neck_full, c.neck[0], 3);
  t["neck.full.bias"] = {c.neck_full};
  t["neck.heat.weight"] = conv_shape(c.neck_heatmap, c.neck_full, 3);
  t["neck.heat.bias"] = {c.neck_heatmap};
  t["head.occupancy.weight"] = conv_shape(c.steps, c.neck_full, 1);
  t["head.occupancy.bias"] = {c.steps};
  t["head.heatmap.weight"] = conv_shape(c.steps, c.neck_heatmap, 1);
  t["head.heatmap.bias"] = {c.steps};
  t["head.trajectory.fc1.weight"] = {c.trajectory_hidden, ch[4]};
  t["head.trajectory.fc1.bias"] = {c.trajectory_hidden};
  t["head.trajectory.fc2.weight"] = {3 * c.steps, c.trajectory_hidden};
  t["head.trajectory.fc2.bias"] = {3 * c.steps};
  return t;
}

std::map<std::string, FloatArray> random_weights(const NetworkConfig& c, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::map<std::string, FloatArray> w;
  for (const auto& entry : network_tensors(c)) {
    // Named, not a structured binding: clang before 16 cannot capture bindings in a lambda.
    const std::string& name = entry.first;
    const auto& shape = entry.second;
    FloatArray a;
    a.shape = shape;
    std::size_t n = 1;
    for (auto d : shape) n *= static_cast<std::size_t>(d);
    a.data.resize(n);
    auto ends = [&](const char* s) {
      const std::string suf = s;
      return name.size() >= suf.size() && name.compare(name.size() - suf.size(), suf.size(), suf) == 0;
    };
    const bool bn = name.find(".bn") != std::string::npos || name.rfind("bn1.", 0) == 0 ||
                    name.find("downsample.1.") != std::string::npos;
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    if (bn) {
      for (float& v : a.data) {
        const float r = u(rng);
        v = ends(".weight") ? 0.4f + 0.2f * r : ends(".running_var") ? 0.5f + r : 0.2f * r - 0.1f;
      }
    } else if (ends(".bias")) {
      for (float& v : a.data) v = 0.02f * u(rng) - 0.01f;
    } else {  // He normal: std sqrt(2 / fan_in)
      std::size_t fan_in = 1;
      for (std::size_t i = 1; i < shape.size(); ++i) fan_in *= static_cast<std::size_t>(shape[i]);
      std::normal_distribution<float> g(0.0f, std::sqrt(2.0f / static_cast<float>(fan_in)));
      for (float& v : a.data) v = g(rng);
    }
    w.emplace(name, std::move(a));
  }
  return w;
}

namespace {

// Weights as NCHW tensors: convolutions [O, I, KH, KW] as they are, fully connected
// [O, I] as [O, I, 1, 1] (the only ranks network_tensors() gives to_tensor).
Tensor to_tensor(const FloatArray& a) {
  Shape s{1, 1, 1, 1};
  for (std::size_t i = 0; i < a.shape.size(); ++i) s[i] = static_cast<int>(a.shape[i]);
  Tensor t(s);
  t.storage() = a.data;
  return t;
}

}  // namespace

Network::Network(const NetworkConfig& config, const std::map<std::string, FloatArray>& weights,
                 ops::ComputeDevice device)
    : config_(config), device_(device), conv_op_(device), nn_(device) {
  const TensorShapes expected = network_tensors(config);
  // Names and shapes first, every problem in one message.
  {
    std::string missing, unexpected, shapes;
    auto text = [](const std::vector<std::int64_t>& shape) {
      std::string t = "[";
      for (std::size_t i = 0; i < shape.size(); ++i) t += (i ? ", " : "") + std::to_string(shape[i]);
      return t + "]";
    };
    for (const auto& [name, shape] : expected) {
      auto it = weights.find(name);
      if (it == weights.end()) missing += "\n  " + name + " " + text(shape);
      else if (it->second.shape != shape) shapes += "\n  " + name + ": " + text(it->second.shape) + ", expected " + text(shape);
    }
    for (const auto& [name, a] : weights)
      if (!expected.count(name) && !is_ignored_tensor(name)) unexpected += "\n  " + name + " " + text(a.shape);
    if (!missing.empty() || !unexpected.empty() || !shapes.empty()) {
      throw SafetensorsError("the weights do not match the network:" +
                             (missing.empty() ? "" : "\nmissing tensors:" + missing) +
                             (unexpected.empty() ? "" : "\nunexpected tensors:" + unexpected) +
                             (shapes.empty() ? "" : "\nwrongly shaped tensors:" + shapes));
    }
  }
  auto folded = [&](const std::string& conv_name, const std::string& bn, int stride, int pad) {
    Conv c;
    c.name = conv_name;
    std::vector<float> w = weights.at(conv_name + ".weight").data;
    try {
      fold_batchnorm(w, c.bias, weights.at(bn + ".weight").data, weights.at(bn + ".bias").data,
                     weights.at(bn + ".running_mean").data, weights.at(bn + ".running_var").data);
    } catch (const std::invalid_argument& e) {
      throw SafetensorsError("tensor '" + bn + ".running_var' (or its BatchNorm's others): " + e.what());
    }
    c.weight = to_tensor(weights.at(conv_name + ".weight"));
    c.weight.storage() = w;
    c.params.stride_h = c.params.stride_w = stride;
    c.params.pad_h = c.params.pad_w = pad;
    return c;
  };
  auto plain = [&](const std::string& name, int pad, bool relu) {
    Conv c;
    c.name = name;
    c.weight = to_tensor(weights.at(name + ".weight"));
    c.bias = weights.at(name + ".bias").data;
    c.params.pad_h = c.params.pad_w = pad;
    c.params.relu = relu;
    return c;
  };
  stem_ = folded("conv1", "bn1", 2, 3);
  stem_.params.relu = true;
  const ResnetPlan plan = resnet_plan(config.encoder.depth);
  bottleneck_ = plan.bottleneck;
  stages_.resize(4);
  for (int s = 0; s < 4; ++s) {
    for (int b = 0; b < plan.blocks[s]; ++b) {
      const std::string p = "layer" + std::to_string(s + 1) + "." + std::to_string(b);
      const int stride = (b == 0 && s > 0) ? 2 : 1;
      Block blk;
      if (bottleneck_) {
        blk.a = folded(p + ".conv1", p + ".bn1", 1, 0);
        blk.b = folded(p + ".conv2", p + ".bn2", stride, 1);
        blk.c = folded(p + ".conv3", p + ".bn3", 1, 0);
        blk.a.params.relu = blk.b.params.relu = blk.c.params.relu = true;
      } else {
        blk.a = folded(p + ".conv1", p + ".bn1", stride, 1);
        blk.b = folded(p + ".conv2", p + ".bn2", 1, 1);
        blk.a.params.relu = blk.b.params.relu = true;
      }
      if (weights.count(p + ".downsample.0.weight")) {
        blk.has_down = true;
        blk.down = folded(p + ".downsample.0", p + ".downsample.1", stride, 0);
      }
      stages_[static_cast<std::size_t>(s)].push_back(std::move(blk));
    }
  }
  for (int i = 0; i < 5; ++i) lateral_conv_[i] = plain("neck.lateral" + std::to_string(i + 1), 0, true);
  for (int i = 0; i < 4; ++i) fuse_conv_[i] = plain("neck.fuse" + std::to_string(i + 1), 1, true);
  full_conv_ = plain("neck.full", 1, true);
  heat_conv_ = plain("neck.heat", 1, true);
  occupancy_head_ = plain("head.occupancy", 0, false);
  heatmap_head_ = plain("head.heatmap", 0, false);
  occupancy_head_.params.sigmoid = heatmap_head_.params.sigmoid = true;
  fc1_w_ = to_tensor(weights.at("head.trajectory.fc1.weight"));
  fc1_b_ = weights.at("head.trajectory.fc1.bias").data;
  fc2_w_ = to_tensor(weights.at("head.trajectory.fc2.weight"));
  fc2_b_ = weights.at("head.trajectory.fc2.bias").data;
  if (!device_.uses_gl()) {  // the CPU kernel's layout, once
    for_each_conv([](Conv& c) { c.packed = kernels::conv2d_pack_weights(c.weight.view(), c.params); });
  } else {
    upload_weights();
  }
}

template <typename F>
void Network::for_each_conv(F&& f) {
  f(stem_);
  for (auto& stage : stages_) {
    for (Block& b : stage) {
      f(b.a);
      f(b.b);
      if (bottleneck_) f(b.c);
      if (b.has_down) f(b.down);
    }
  }
  for (Conv& c : lateral_conv_) f(c);
  for (Conv& c : fuse_conv_) f(c);
  for (Conv* c : {&full_conv_, &heat_conv_, &occupancy_head_, &heatmap_head_}) f(*c);
}

void Network::upload_weights() {
  for_each_conv([](Conv& c) {
    c.gpu_weight.upload_f32(c.weight.data(), c.weight.shape());
    if (!c.bias.empty()) c.gpu_bias.assign(c.bias.data(), c.bias.size() * 4);
  });
  g_fc1_w_.upload_f32(fc1_w_.data(), fc1_w_.shape());
  g_fc2_w_.upload_f32(fc2_w_.data(), fc2_w_.shape());
  g_fc1_b_.assign(fc1_b_.data(), fc1_b_.size() * 4);
  g_fc2_b_.assign(fc2_b_.data(), fc2_b_.size() * 4);
}

Network Network::from_file(const NetworkConfig& config, const std::string& path, ops::ComputeDevice device) {
  const SafeTensors st = SafeTensors::open(path);
  std::map<std::string, FloatArray> w;
  for (const auto& name : st.names()) {
    if (is_ignored_tensor(name)) continue;
    w.emplace(name, st.read(name));
  }
  try {
    return Network(config, w, std::move(device));
  } catch (const SafetensorsError& e) {
    throw SafetensorsError(path + ": " + e.what());
  }
}

namespace {
const Shape& shape_of(const Tensor& t) { return t.shape(); }
const Shape& shape_of(const gl::GpuTensor& t) { return t.shape; }
}  // namespace

template <typename T, typename F>
void Network::step(const char* name, const T& out, double macs_per_output, F&& run) {
  const auto t0 = std::chrono::steady_clock::now();
  run();
  const double flops = 2.0 * static_cast<double>(shape_count(shape_of(out))) * macs_per_output;
  flops_ += flops;
  if (!profiling_) return;
  if (device_.uses_gl()) device_.runtime().finish();
  timings_.push_back({name, shape_string(shape_of(out)), flops,
                      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count()});
}

void Network::conv(const Conv& c, const gl::GpuTensor& in, gl::GpuTensor& out, const gl::GpuTensor* residual) {
  const Shape& w = c.weight.shape();
  step(c.name.c_str(), out, static_cast<double>(w[1]) * w[2] * w[3], [&] {
    conv_op_.run_gpu(in, c.gpu_weight, c.bias.empty() ? nullptr : &c.gpu_bias, residual, c.params, out);
  });
}

void Network::conv(const Conv& c, const Tensor& in, Tensor& out, const Tensor* residual) {
  const Shape& w = c.weight.shape();
  step(c.name.c_str(), out, static_cast<double>(w[1]) * w[2] * w[3], [&] {
    conv_op_.run(in, c.weight, c.bias, residual, c.params, out, 0, packed_of(c));
  });
}

void Network::check_input_shape(const Shape& s) const {
  if (s[0] != 1 || s[1] != config_.encoder.in_channels || s[2] % 32 != 0 || s[3] % 32 != 0 || s[2] < 32 || s[3] < 32) {
    throw std::invalid_argument("network input must be [1, " + std::to_string(config_.encoder.in_channels) +
                                ", H, W] with H and W multiples of 32, got " + shape_string(s));
  }
}

const NetworkOutputs& Network::forward(const Tensor& input) {
  check_input_shape(input.shape());
  for (std::size_t i = 0; i < input.size(); ++i) {
    if (!std::isfinite(input.data()[i])) {
      throw std::invalid_argument("network input holds NaN or Inf at flat index " + std::to_string(i));
    }
  }
  timings_.clear();
  flops_ = 0;
  if (!device_.uses_gl()) {
    run_graph(input, cpu_);
    return cpu_;
  }
  // GL: the input goes up, every step stays on the device, the outputs come down once.
  gpu_.input.upload_f32(input.data(), input.shape());
  return forward_on_gpu();
}

gl::GpuTensor& Network::device_input(const Shape& shape) {
  if (!device_.uses_gl()) throw std::logic_error("Network::device_input on a CPU network");
  check_input_shape(shape);
  gpu_.input.allocate(shape, gl::DType::F32);
  return gpu_.input;
}

const NetworkOutputs& Network::forward_resident() {
  if (!device_.uses_gl()) throw std::logic_error("Network::forward_resident on a CPU network");
  check_input_shape(gpu_.input.shape);
  timings_.clear();
  flops_ = 0;
  return forward_on_gpu();
}

const NetworkOutputs& Network::forward_on_gpu() {
  run_graph(gpu_.input, gpu_);
  auto down = [](const gl::GpuTensor& g, Tensor& t) {
    t.resize(g.shape);
    g.download_f32(t.data());
  };
  down(gpu_.trajectory, cpu_.trajectory);
  if (download_heatmap_) down(gpu_.heatmap, cpu_.heatmap);
  else cpu_.heatmap.resize(gpu_.heatmap.shape);
  if (download_occupancy_) down(gpu_.occupancy, cpu_.occupancy);
  else cpu_.occupancy.resize(gpu_.occupancy.shape);
  if (download_features_) {
    for (std::size_t i = 0; i < 5; ++i) down(gpu_.features[i], cpu_.features[i]);
  }
  return cpu_;
}

std::vector<std::pair<std::string, Tensor>> Network::neck_levels() const {
  std::vector<std::pair<std::string, Tensor>> levels;
  auto add = [&](const std::string& name, const Tensor& cpu, const gl::GpuTensor& gpu) {
    Tensor t = cpu;
    if (device_.uses_gl()) {
      t.resize(gpu.shape);
      gpu.download_f32(t.data());
    }
    levels.emplace_back(name, std::move(t));
  };
  add("neck.level5", cpu_.lat[4], gpu_.lat[4]);
  for (int i = 3; i >= 0; --i) add("neck.level" + std::to_string(i + 1), cpu_.level[i], gpu_.level[i]);
  add("neck.full", cpu_.full, gpu_.full);
  return levels;
}

void Network::fc(int layer, const Tensor& in, Tensor& out) {
  if (layer == 1) nn_.linear(in, fc1_w_, fc1_b_, true, out);
  else nn_.linear(in, fc2_w_, fc2_b_, false, out);
}

void Network::fc(int layer, const gl::GpuTensor& in, gl::GpuTensor& out) {
  if (layer == 1) nn_.linear_gpu(in, g_fc1_w_, &g_fc1_b_, true, out);
  else nn_.linear_gpu(in, g_fc2_w_, &g_fc2_b_, false, out);
}

void Network::upsampled_conv(const Conv& c, const char* step_name, const Tensor& in, Tensor&, Tensor& out) {
  const Shape& w = c.weight.shape();
  step(step_name, out, static_cast<double>(w[1]) * w[2] * w[3], [&] {
    conv_op_.run_upsampled(in, c.weight, c.bias, c.params, nullptr, {}, {}, out, packed_of(c));
  });
}

void Network::upsampled_conv(const Conv& c, const char*, const gl::GpuTensor& in, gl::GpuTensor& up, gl::GpuTensor& out) {
  step("upsample", up, 0, [&] { upsample(in, up); });
  conv(c, up, out);
}

void Network::heat_and_heatmap(const Tensor& in, Tensor&, Tensor&, Tensor& heatmap) {
  // The heat tile goes through the head's 1x1 convolution and sigmoid while in cache, and
  // the upsampled rows are made as the 3x3 reads them (kernels::conv2d_upsampled_cpu).
  const Shape& wh = heat_conv_.weight.shape();
  const Shape& wt = heatmap_head_.weight.shape();
  step("upsample+neck.heat+head.heatmap", heatmap, static_cast<double>(wh[1]) * wh[2] * wh[3] * wh[0] / wt[0] + wt[1], [&] {
    conv_op_.run_upsampled(in, heat_conv_.weight, heat_conv_.bias, heat_conv_.params, &heatmap_head_.weight,
                           heatmap_head_.bias, heatmap_head_.params, heatmap, packed_of(heat_conv_), packed_of(heatmap_head_));
  });
}

void Network::heat_and_heatmap(const gl::GpuTensor& in, gl::GpuTensor& up, gl::GpuTensor& heat, gl::GpuTensor& heatmap) {
  step("upsample", up, 0, [&] { upsample(in, up); });
  conv(heat_conv_, up, heat);
  conv(heatmap_head_, heat, heatmap);
}

template <typename T>
void Network::run_graph(const T& input, Activations<T>& x) {
  // Encoder: C1 at stride 2, then the four stages; each stage's last block writes C2..C5.
  conv(stem_, input, x.features[0]);
  step("maxpool", x.pooled, 0, [&] { max_pool(x.features[0], x.pooled); });
  x.blocks.resize(4);
  const T* cur = &x.pooled;
  for (std::size_t st = 0; st < 4; ++st) {
    x.blocks[st].resize(stages_[st].size());
    for (std::size_t i = 0; i < stages_[st].size(); ++i) {
      const Block& b = stages_[st][i];
      auto& [ta, tb, tdown, tout] = x.blocks[st][i];
      T& result = i + 1 == stages_[st].size() ? x.features[st + 1] : tout;
      const T* identity = cur;
      if (b.has_down) {
        conv(b.down, *cur, tdown);
        identity = &tdown;
      }
      conv(b.a, *cur, ta);
      if (bottleneck_) {
        conv(b.b, ta, tb);
        conv(b.c, tb, result, identity);  // bias + residual + ReLU fused
      } else {
        conv(b.b, ta, result, identity);
      }
      cur = &result;
    }
  }
  // Neck: top-down with skips, then the input resolution and twice it.
  for (int i = 0; i < 5; ++i) conv(lateral_conv_[i], x.features[static_cast<std::size_t>(i)], x.lat[i]);
  for (int i = 3; i >= 0; --i) {
    step("upsample", x.up[i], 0, [&] { upsample(i == 3 ? x.lat[4] : x.level[i + 1], x.up[i]); });
    step("concat", x.cat[i], 0, [&] { concat(x.up[i], x.lat[i], x.cat[i]); });
    conv(fuse_conv_[i], x.cat[i], x.level[i]);
  }
  upsampled_conv(full_conv_, "upsample+neck.full", x.level[0], x.up[4], x.full);
  // Heads (sigmoid fused into their convolutions).
  heat_and_heatmap(x.full, x.up[5], x.heat, x.heatmap);
  conv(occupancy_head_, x.full, x.occupancy);
  step("avgpool", x.gap, 0, [&] { avg_pool(x.features[4], x.gap); });
  step("head.trajectory.fc1", x.hidden, fc1_w_.shape()[1], [&] { fc(1, x.gap, x.hidden); });
  step("head.trajectory.fc2", x.trajectory, fc2_w_.shape()[1], [&] { fc(2, x.hidden, x.trajectory); });
}

}  // namespace hoplan::nn
