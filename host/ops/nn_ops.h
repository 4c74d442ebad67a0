#pragma once
// The network's small ops on a ComputeDevice: max pool, global average pool, x2
// upsampling, fully connected, sigmoid, channel concatenation (kernels/ for semantics).
#include <span>

#include "host/gl/buffer.h"
#include "host/ops/device.h"
#include "host/tensor/tensor.h"
#include "kernels/pool2d.h"
#include "kernels/upsample2x.h"

namespace hoplan::ops {

class NnOps {
 public:
  explicit NnOps(ComputeDevice device) : device_(std::move(device)) {}
  void max_pool2d(const Tensor& in, const kernels::Pool2dParams& p, Tensor& out);
  void global_avg_pool(const Tensor& in, Tensor& out);
  void upsample2x(const Tensor& in, kernels::UpsampleMode mode, Tensor& out);
  void linear(const Tensor& in, const Tensor& weight, std::span<const float> bias, bool relu, Tensor& out);
  void sigmoid(Tensor& t);  // in place
  void concat_channels(const Tensor& a, const Tensor& b, Tensor& out);

 private:
  ComputeDevice device_;
  gl::Buffer a_, b_, c_, d_;
};

}  // namespace hoplan::ops
