#include "host/train/model.h"

#include <cmath>
#include <random>
#include <stdexcept>

namespace hoplan::train {

namespace {

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}
bool is_buffer(const std::string& name) { return ends_with(name, ".running_mean") || ends_with(name, ".running_var"); }
// A BatchNorm's affine parameters (bn1.*, layerN.B.bnK.*, downsample.1.*).
bool is_bn(const std::string& name) {
  return name.rfind("bn1.", 0) == 0 || name.find(".bn") != std::string::npos || name.find("downsample.1.") != std::string::npos;
}

torch::Tensor to_torch(const nn::FloatArray& a) {
  return torch::from_blob(const_cast<float*>(a.data.data()), a.shape, torch::kFloat32).clone();
}

torch::Tensor upsample(const torch::Tensor& x) {
  return torch::upsample_bilinear2d(x, {2 * x.size(2), 2 * x.size(3)}, false);
}

torch::Tensor trajectory_scale(int steps) {
  std::vector<float> s;
  for (int t = 0; t < steps; ++t) s.insert(s.end(), {kTrajectoryScaleXY, kTrajectoryScaleXY, kTrajectoryScaleHeading});
  return torch::tensor(s);
}

}  // namespace

Model::Model(const nn::NetworkConfig& config, std::uint32_t seed) : config_(config), trajectory_scale_(trajectory_scale(config.steps)) {
  std::mt19937 rng(seed);
  const nn::ResnetPlan plan = nn::resnet_plan(config.encoder.depth);
  const std::string last_bn = plan.bottleneck ? ".bn3." : ".bn2.";
  for (const auto& [name, shape] : nn::network_tensors(config)) {
    std::int64_t n = 1;
    for (auto d : shape) n *= d;
    std::vector<float> v(static_cast<std::size_t>(n), 0.0f);
    if (ends_with(name, ".running_var")) {
      std::fill(v.begin(), v.end(), 1.0f);
    } else if (ends_with(name, ".running_mean")) {
      // zeros
    } else if (is_bn(name)) {
      const bool block_end = name.rfind("layer", 0) == 0 && name.find(last_bn) != std::string::npos;
      if (ends_with(name, ".weight")) std::fill(v.begin(), v.end(), block_end ? 0.0f : 1.0f);
    } else if (ends_with(name, ".bias")) {
      if (name == "head.heatmap.bias") std::fill(v.begin(), v.end(), -4.6f);         // sigmoid -> 0.01
      else if (name == "head.occupancy.bias") std::fill(v.begin(), v.end(), -3.9f);  // sigmoid -> 0.02
    } else {
      std::int64_t fan_in = 1;
      for (std::size_t i = 1; i < shape.size(); ++i) fan_in *= shape[i];
      const bool head = name.rfind("head.", 0) == 0 && name != "head.trajectory.fc1.weight";
      const double sd = head ? 0.01 : std::sqrt(2.0 / static_cast<double>(fan_in));
      std::normal_distribution<float> g(0.0f, static_cast<float>(sd));
      for (float& x : v) x = g(rng);
    }
    torch::Tensor t = torch::from_blob(v.data(), shape, torch::kFloat32).clone();
    if (t.dim() == 4) t = t.contiguous(torch::MemoryFormat::ChannelsLast);  // see forward
    if (is_buffer(name)) {
      buffers_.emplace(name, t);
    } else {
      params_.emplace(name, t.set_requires_grad(true));
    }
  }
}

Model::Model(const nn::NetworkConfig& config, const std::map<std::string, nn::FloatArray>& weights)
    : config_(config), trajectory_scale_(trajectory_scale(config.steps)) {
  for (const auto& [name, shape] : nn::network_tensors(config)) {
    auto it = weights.find(name);
    if (it == weights.end()) throw std::invalid_argument("weights: missing tensor " + name);
    if (it->second.shape != shape) throw std::invalid_argument("weights: tensor " + name + " has the wrong shape");
    torch::Tensor t = to_torch(it->second);
    if (name == "head.trajectory.fc2.weight") t = t / trajectory_scale_.unsqueeze(1);
    if (name == "head.trajectory.fc2.bias") t = t / trajectory_scale_;
    if (t.dim() == 4) t = t.contiguous(torch::MemoryFormat::ChannelsLast);
    if (is_buffer(name)) buffers_.emplace(name, t);
    else params_.emplace(name, t.set_requires_grad(true));
  }
}

std::vector<torch::Tensor> Model::parameters() const {
  std::vector<torch::Tensor> p;
  for (const auto& [name, t] : params_) p.push_back(t);
  return p;
}

const torch::Tensor& Model::P(const std::string& name) const {
  auto it = params_.find(name);
  if (it == params_.end()) throw std::out_of_range("model: no parameter " + name);
  return it->second;
}

torch::Tensor Model::bn(const torch::Tensor& x, const std::string& name, bool training, const BatchSync* sync) {
  torch::Tensor& mean = buffers_.at(name + ".running_mean");
  torch::Tensor& var = buffers_.at(name + ".running_var");
  const torch::Tensor& w = P(name + ".weight");
  const torch::Tensor& b = P(name + ".bias");
  if (!training || !sync) return torch::batch_norm(x, w, b, mean, var, training, 0.1, 1e-5, false);
  // Data-parallel: statistics over every rank's batch (ranks hold equal batches).
  // Two passes (mean, then the centred second moment): E[x^2] - E[x]^2 in float loses
  // the variance of channels whose mean is large against their spread.
  const torch::Tensor m = sync->mean(x.mean({0, 2, 3}));
  const torch::Tensor v = sync->mean((x - m.view({1, -1, 1, 1})).square().mean({0, 2, 3}));
  {
    torch::NoGradGuard no_grad;
    const double n = static_cast<double>(x.numel() / x.size(1)) * sync->world;  // samples per channel, all ranks
    mean.mul_(0.9).add_(0.1 * m.detach());
    var.mul_(0.9).add_(0.1 * v.detach() * (n / std::max(n - 1.0, 1.0)));
  }
  const torch::Tensor inv = torch::rsqrt(v + 1e-5);
  return (x - m.view({1, -1, 1, 1})) * (inv * w).view({1, -1, 1, 1}) + b.view({1, -1, 1, 1});
}

Outputs Model::forward(const torch::Tensor& input, bool training, const BatchSync* sync) {
  const nn::ResnetPlan plan = nn::resnet_plan(config_.encoder.depth);
  auto conv = [&](const torch::Tensor& x, const std::string& name, int stride, int pad, bool bias) {
    return torch::conv2d(x, P(name + ".weight"), bias ? P(name + ".bias") : torch::Tensor(), stride, pad);
  };
  std::vector<torch::Tensor> c;
  // Channels-last activations and weights: libtorch's CPU convolutions run about 3x
  // faster so at the heatmap's 448 x 448 (measured, docs/training.md).
  auto x = torch::relu(bn(conv(input.contiguous(torch::MemoryFormat::ChannelsLast), "conv1", 2, 3, false), "bn1", training, sync));
  c.push_back(x);
  x = torch::max_pool2d(x, 3, 2, 1);
  for (int s = 0; s < 4; ++s) {
    for (int b = 0; b < plan.blocks[s]; ++b) {
      const std::string p = "layer" + std::to_string(s + 1) + "." + std::to_string(b);
      const int stride = (b == 0 && s > 0) ? 2 : 1;
      torch::Tensor identity =
          params_.count(p + ".downsample.0.weight")
              ? bn(conv(x, p + ".downsample.0", stride, 0, false), p + ".downsample.1", training, sync)
              : x;
      torch::Tensor y;
      if (plan.bottleneck) {
        y = torch::relu(bn(conv(x, p + ".conv1", 1, 0, false), p + ".bn1", training, sync));
        y = torch::relu(bn(conv(y, p + ".conv2", stride, 1, false), p + ".bn2", training, sync));
        y = bn(conv(y, p + ".conv3", 1, 0, false), p + ".bn3", training, sync);
      } else {
        y = torch::relu(bn(conv(x, p + ".conv1", stride, 1, false), p + ".bn1", training, sync));
        y = bn(conv(y, p + ".conv2", 1, 1, false), p + ".bn2", training, sync);
      }
      x = torch::relu(y + identity);
    }
    c.push_back(x);
  }
  std::vector<torch::Tensor> lat;
  for (int i = 0; i < 5; ++i) lat.push_back(torch::relu(conv(c[static_cast<std::size_t>(i)], "neck.lateral" + std::to_string(i + 1), 1, 0, true)));
  torch::Tensor level = lat[4];
  for (int i = 3; i >= 0; --i)
    level = torch::relu(conv(torch::cat({upsample(level), lat[static_cast<std::size_t>(i)]}, 1), "neck.fuse" + std::to_string(i + 1), 1, 1, true));
  const auto full = torch::relu(conv(upsample(level), "neck.full", 1, 1, true));
  const auto heat = torch::relu(conv(upsample(full), "neck.heat", 1, 1, true));
  Outputs o;
  o.occupancy = conv(full, "head.occupancy", 1, 0, true);
  o.heatmap = conv(heat, "head.heatmap", 1, 0, true);
  const auto g = c[4].mean({2, 3});
  const auto h = torch::relu(torch::linear(g, P("head.trajectory.fc1.weight"), P("head.trajectory.fc1.bias")));
  o.trajectory = torch::linear(h, P("head.trajectory.fc2.weight"), P("head.trajectory.fc2.bias")) * trajectory_scale_;
  return o;
}

Outputs Model::eval_forward(const torch::Tensor& input) {
  torch::NoGradGuard no_grad;
  Outputs o = forward(input, false);
  o.heatmap = torch::sigmoid(o.heatmap);
  o.occupancy = torch::sigmoid(o.occupancy);
  return o;
}

std::map<std::string, nn::FloatArray> Model::export_weights() const {
  std::map<std::string, nn::FloatArray> out;
  auto put = [&](const std::string& name, torch::Tensor t) {
    t = t.detach().to(torch::kCPU, torch::kFloat32).contiguous();
    if (name == "head.trajectory.fc2.weight") t = t * trajectory_scale_.unsqueeze(1);
    if (name == "head.trajectory.fc2.bias") t = t * trajectory_scale_;
    nn::FloatArray a;
    a.shape.assign(t.sizes().begin(), t.sizes().end());
    a.data.assign(t.data_ptr<float>(), t.data_ptr<float>() + t.numel());
    out.emplace(name, std::move(a));
  };
  for (const auto& [name, t] : params_) put(name, t);
  for (const auto& [name, t] : buffers_) put(name, t);
  return out;
}

torch::Tensor imitation_loss(const torch::Tensor& pred, const torch::Tensor& target, double alpha) {
  const std::int64_t steps = pred.size(1) / 3;
  const auto t = torch::arange(1, steps + 1, torch::kFloat32);
  const auto w = torch::exp(t / (alpha * static_cast<double>(steps)));  // [T]
  const auto l1 = (pred - target).abs().view({pred.size(0), steps, 3}).sum(2);  // [B, T]
  return (l1 * w).sum(1).mean();
}

namespace {

// The focal loss and its gradient in one pass over the pixels (the dense tensor form
// allocates a dozen [B, T, 448, 448] temporaries and costs more than the network).
struct FocalLoss : torch::autograd::Function<FocalLoss> {
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& logits_in,
                               const torch::Tensor& target_in, double alpha, double beta) {
    // Channels-last throughout (the network's layout; the loader writes the target so):
    // element k is (b, y, x, t) with t = k % T. The transcendental parts run as torch's
    // vectorised ops; the loop below is arithmetic only.
    const auto cl = torch::MemoryFormat::ChannelsLast;
    const torch::Tensor logits = logits_in.detach().contiguous(cl), target = target_in.contiguous(cl);
    const std::int64_t steps = logits.size(1), count = logits.numel();
    const torch::Tensor p_t = torch::sigmoid(logits), softplus_t = torch::softplus(logits);  // log(1 - p) = -softplus
    const torch::Tensor positives = target.eq(1.0f).sum({2, 3}).to(torch::kFloat64).clamp_min(1.0);  // [B, T]
    const torch::Tensor scale_t = (1.0 / (positives * static_cast<double>(logits.size(0)))).contiguous();
    const double* scale = scale_t.data_ptr<double>();
    torch::Tensor grad = torch::empty_like(logits);
    const float* x = logits.data_ptr<float>();
    const float* y = target.data_ptr<float>();
    const float* pp = p_t.data_ptr<float>();
    const float* sp = softplus_t.data_ptr<float>();
    float* g = grad.data_ptr<float>();
    const bool fast = alpha == 2.0 && beta == 4.0;
    const float a = static_cast<float>(alpha), bb = static_cast<float>(beta);
    const std::int64_t per_sample = count / logits.size(0);
    const std::int64_t chunks = logits.size(0) * 64;
    std::vector<double> chunk_loss(static_cast<std::size_t>(chunks), 0.0);
    at::parallel_for(0, chunks, 1, [&](std::int64_t c0, std::int64_t c1) {
      for (std::int64_t c = c0; c < c1; ++c) {
        const std::int64_t b = c / 64;
        std::int64_t begin = b * per_sample + (c % 64) * per_sample / 64, end = b * per_sample + (c % 64 + 1) * per_sample / 64;
        begin -= begin % steps;
        if (c % 64 != 63) end -= end % steps;
        const double* sb = scale + b * steps;
        double sum = 0;
        for (std::int64_t k = begin; k < end; ++k) {
          const std::int64_t t = k % steps;
          const float p = pp[k], q1 = 1.0f - p;
          const float log_q = -sp[k], log_p = x[k] + log_q;
          float l, d;
          if (y[k] == 1.0f) {
            const float qa = fast ? q1 * q1 : std::pow(q1, a);
            l = -qa * log_p;
            d = qa * (a * p * log_p - q1);
          } else {
            const float w1 = 1.0f - y[k];
            const float w = fast ? (w1 * w1) * (w1 * w1) : std::pow(w1, bb);
            const float pa = fast ? p * p : std::pow(p, a);
            l = -w * pa * log_q;
            d = -w * pa * (a * q1 * log_q - p);
          }
          sum += static_cast<double>(l) * sb[t];
          g[k] = static_cast<float>(static_cast<double>(d) * sb[t]);
        }
        chunk_loss[static_cast<std::size_t>(c)] = sum;
      }
    });
    double total = 0;
    for (double v : chunk_loss) total += v;
    ctx->save_for_backward({grad});
    return torch::tensor(static_cast<float>(total));
  }
  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx, torch::autograd::variable_list g) {
    const torch::Tensor grad = ctx->get_saved_variables()[0];
    return {grad * g[0], torch::Tensor(), torch::Tensor(), torch::Tensor()};
  }
};

}  // namespace

torch::Tensor heatmap_loss(const torch::Tensor& logits, const torch::Tensor& target, double alpha, double beta) {
  if (logits.sizes() != target.sizes() || logits.dim() != 4)
    throw std::invalid_argument("heatmap_loss: logits and target must be [B, T, H, W] of one shape");
  return FocalLoss::apply(logits.to(torch::kFloat32), target.to(torch::kFloat32), alpha, beta);
}

torch::Tensor occupancy_loss(const torch::Tensor& logits, const torch::Tensor& target) {
  const auto bce = torch::binary_cross_entropy_with_logits(logits, target, {}, {}, at::Reduction::None);
  return bce.mean({2, 3}).sum(1).mean();
}

Losses compute_losses(const Outputs& out, const torch::Tensor& trajectory, const torch::Tensor& heatmap,
                      const torch::Tensor& occupancy, const LossWeights& w) {
  Losses l;
  l.imitation = imitation_loss(out.trajectory, trajectory, w.imitation_alpha);
  l.occupancy = occupancy_loss(out.occupancy, occupancy);
  l.total = w.imitation * l.imitation + w.occupancy * l.occupancy;
  if (w.heatmap > 0) {
    l.heatmap = heatmap_loss(out.heatmap, heatmap, w.focal_alpha, w.focal_beta);
    l.total = l.total + w.heatmap * l.heatmap;
  } else {
    l.heatmap = torch::zeros({});
  }
  return l;
}

}  // namespace hoplan::train
