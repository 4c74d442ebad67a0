#pragma once
// The hoplan network (docs/conventions.md): a torchvision-named ResNet encoder on the 6-channel
// raster (C1..C5), a thin UNet neck (1x1 lateral convolutions, x2 bilinear upsampling,
// concatenation, 3x3 convolutions) up to the input resolution and once more for the
// heatmap, and three heads: trajectory (global average of C5, two fully connected
// layers to T x 3), heatmap [T, 2H, 2W] and occupancy [T, H, W], both after sigmoid.
// BatchNorm is folded at load; buffers are allocated once per input size and reused.
#include <array>
#include <map>
#include <string>
#include <vector>

#include "host/nn/resnet.h"
#include "host/ops/conv2d_op.h"
#include "host/ops/nn_ops.h"

namespace hoplan::nn {

struct NetworkConfig {
  EncoderConfig encoder;
  int steps = 16;                                   // T
  std::vector<int> neck = {32, 48, 64, 96, 128};    // lateral channels at C1..C5
  int neck_full = 32;                               // channels at the input resolution
  int neck_heatmap = 16;                            // channels at twice the input resolution
  int trajectory_hidden = 256;
};

// "hoplan-r50" (the paper), "hoplan-r18-small" (ResNet-18 at width 0.5, for CPU work
// and tests). Throws std::invalid_argument listing the presets.
NetworkConfig network_preset(const std::string& name);

// The trained model that ships with hoplan for a preset: models/<preset>.safetensors of
// the source tree (env HOPLAN_MODELS names another folder). Throws std::invalid_argument
// naming the missing file.
std::string shipped_weights(const std::string& preset);

// Every tensor the network's weights file holds, with its shape (encoder + neck + heads).
TensorShapes network_tensors(const NetworkConfig& c);

// He-initialised random weights (BatchNorm near identity), deterministic per seed.
std::map<std::string, FloatArray> random_weights(const NetworkConfig& c, std::uint32_t seed);

// One step of a profiled forward pass.
struct LayerTiming {
  std::string name;   // weight names' prefix ("layer2.0.conv2", "neck.fuse1") or the op
  std::string shape;  // output shape
  double flops = 0;   // 2 x multiply-adds (convolutions, fully connected); 0 for the rest
  double ms = 0;
};

// The outputs as host tensors (T = Tensor) or, inside a GL forward, device buffers.
template <typename T>
struct OutputsOf {
  T trajectory;  // [1, T * 3, 1, 1]: (x, y, heading) per step
  T heatmap;     // [1, T, 2H, 2W]
  T occupancy;   // [1, T, H, W]
  std::vector<T> features = std::vector<T>(5);  // C1..C5
};
using NetworkOutputs = OutputsOf<Tensor>;

class Network {
 public:
  // Checks names and shapes (one error listing every problem), reads, folds BatchNorm.
  Network(const NetworkConfig& config, const std::map<std::string, FloatArray>& weights, ops::ComputeDevice device);
  static Network from_file(const NetworkConfig& config, const std::string& path, ops::ComputeDevice device);

  // input [1, in_channels, H, W] with H, W multiples of 32. Throws std::invalid_argument
  // for a wrong shape or NaN/Inf in the input.
  const NetworkOutputs& forward(const Tensor& input);
  // GL only: the input buffer of the next forward_resident, shaped [1, in_channels, H, W]
  // (checked as forward checks), for an op that writes it on the device (the feature raster).
  gl::GpuTensor& device_input(const Shape& shape);
  // GL only: forward on what device_input() holds, which never crossed the bus and is not
  // checked for NaN here (the raster op validates its primitives).
  const NetworkOutputs& forward_resident();
  const NetworkConfig& config() const { return config_; }

  // The neck's levels of the last forward, coarse to fine: "neck.level5" (C5's lateral),
  // "neck.level4".."neck.level1" (after each fuse), "neck.full" (input resolution); copies
  // (read back from the device on GL).
  std::vector<std::pair<std::string, Tensor>> neck_levels() const;

  // GL: whether forward also reads C1..C5 back (on by default; the three outputs always are).
  void set_download_features(bool on) { download_features_ = on; }
  // GL: whether forward reads the heatmap back (on by default). Off, outputs().heatmap has
  // its shape but not this forward's values: the heatmap is read where it lies, in
  // gpu_heatmap() (valid after a GL forward).
  void set_download_heatmap(bool on) { download_heatmap_ = on; }
  const gl::GpuTensor& gpu_heatmap() const { return gpu_.heatmap; }
  // GL: the same for the occupancy head (on by default), read where it lies in gpu_occupancy().
  void set_download_occupancy(bool on) { download_occupancy_ = on; }
  const gl::GpuTensor& gpu_occupancy() const { return gpu_.occupancy; }
  // When on, each forward records every step's wall time (after a device sync on GL).
  void set_profiling(bool on) { profiling_ = on; }
  const std::vector<LayerTiming>& layer_timings() const { return timings_; }
  // 2 x multiply-adds of the last forward pass (convolutions and fully connected).
  double last_forward_flops() const { return flops_; }

 private:
  struct Conv {
    std::string name;
    Tensor weight;
    std::vector<float> bias;
    kernels::Conv2dParams params;
    kernels::Conv2dPackedWeights packed;  // for the CPU kernel (empty on GL)
    gl::GpuTensor gpu_weight;             // on GL: uploaded once at load
    gl::Buffer gpu_bias;
  };
  // The CPU kernel's packed weights of c, or null where there are none (a GL network).
  static const kernels::Conv2dPackedWeights* packed_of(const Conv& c) { return c.packed.groups > 0 ? &c.packed : nullptr; }
  struct Block {
    Conv a, b, c;  // c unused for basic blocks
    bool has_down = false;
    Conv down;
  };
  // Every activation of a forward pass, allocated once per input size: host tensors on
  // the CPU, device buffers on GL (where nothing leaves the device between steps).
  template <typename T>
  struct Activations : OutputsOf<T> {
    T input, pooled, lat[5], level[5], up[6], cat[4], full, heat, gap, hidden;
    std::vector<std::vector<std::array<T, 4>>> blocks;  // per stage, per block: a, b, downsample, output
  };
  void conv(const Conv& c, const Tensor& in, Tensor& out, const Tensor* residual = nullptr);
  void conv(const Conv& c, const gl::GpuTensor& in, gl::GpuTensor& out, const gl::GpuTensor* residual = nullptr);
  template <typename F>
  void for_each_conv(F&& f);
  void upload_weights();
  void check_input_shape(const Shape& s) const;
  // GL: after the input is on the device, the graph and the outputs asked for read back.
  const NetworkOutputs& forward_on_gpu();
  // The graph, once for both devices (the steps below pick the device by argument type).
  template <typename T>
  void run_graph(const T& input, Activations<T>& x);
  void max_pool(const Tensor& in, Tensor& out) { nn_.max_pool2d(in, {3, 2, 1}, out); }
  void max_pool(const gl::GpuTensor& in, gl::GpuTensor& out) { nn_.max_pool2d_gpu(in, {3, 2, 1}, out); }
  void upsample(const Tensor& in, Tensor& out) { nn_.upsample2x(in, kernels::UpsampleMode::Bilinear, out); }
  void upsample(const gl::GpuTensor& in, gl::GpuTensor& out) {
    nn_.upsample2x_gpu(in, kernels::UpsampleMode::Bilinear, out);
  }
  void concat(const Tensor& a, const Tensor& b, Tensor& out) { nn_.concat_channels(a, b, out); }
  void concat(const gl::GpuTensor& a, const gl::GpuTensor& b, gl::GpuTensor& out) { nn_.concat_channels_gpu(a, b, out); }
  void avg_pool(const Tensor& in, Tensor& out) { nn_.global_avg_pool(in, out); }
  void avg_pool(const gl::GpuTensor& in, gl::GpuTensor& out) { nn_.global_avg_pool_gpu(in, out); }
  void fc(int layer, const Tensor& in, Tensor& out);  // layer 1 (with ReLU) or 2
  void fc(int layer, const gl::GpuTensor& in, gl::GpuTensor& out);
  // neck.heat then the heatmap head: fused on the CPU (the heat map is never written).
  // The neck's last two levels: upsample2x, then a 3x3 (neck.full; neck.heat with the
  // heatmap head). On the CPU one fused kernel each (the upsampled image is never
  // written; `up` stays empty); on GL the upsample into `up`, then the convolutions.
  void upsampled_conv(const Conv& c, const char* step_name, const Tensor& in, Tensor& up, Tensor& out);
  void upsampled_conv(const Conv& c, const char* step_name, const gl::GpuTensor& in, gl::GpuTensor& up, gl::GpuTensor& out);
  void heat_and_heatmap(const Tensor& in, Tensor& up, Tensor& heat, Tensor& heatmap);
  void heat_and_heatmap(const gl::GpuTensor& in, gl::GpuTensor& up, gl::GpuTensor& heat, gl::GpuTensor& heatmap);
  // Runs one step; counts its FLOPs (2 x out.size() x macs_per_output) and, when
  // profiling, records its time.
  template <typename T, typename F>
  void step(const char* name, const T& out, double macs_per_output, F&& run);

  NetworkConfig config_;
  ops::ComputeDevice device_;
  ops::Conv2dOp conv_op_;
  ops::NnOps nn_;
  Conv stem_;
  std::vector<std::vector<Block>> stages_;
  Conv lateral_conv_[5], fuse_conv_[4], full_conv_, heat_conv_, occupancy_head_, heatmap_head_;
  Tensor fc1_w_, fc2_w_;
  std::vector<float> fc1_b_, fc2_b_;
  gl::GpuTensor g_fc1_w_, g_fc2_w_;
  gl::Buffer g_fc1_b_, g_fc2_b_;
  bool download_features_ = true;
  bool download_heatmap_ = true;
  bool download_occupancy_ = true;
  bool bottleneck_ = true;
  bool profiling_ = false;
  double flops_ = 0;
  std::vector<LayerTiming> timings_;
  Activations<Tensor> cpu_;  // on GL, only its outputs are used (read back into)
  Activations<gl::GpuTensor> gpu_;
};

}  // namespace hoplan::nn
