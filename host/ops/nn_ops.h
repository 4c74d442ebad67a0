#pragma once
// The network's small ops on a ComputeDevice: max pool, global average pool, x2
// upsampling, fully connected, sigmoid, channel concatenation (kernels/ for semantics).
#include <span>
#include <vector>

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

  // GL only, resident on the device (no transfers); outputs are allocated.
  void max_pool2d_gpu(const gl::GpuTensor& in, const kernels::Pool2dParams& p, gl::GpuTensor& out);
  void global_avg_pool_gpu(const gl::GpuTensor& in, gl::GpuTensor& out);
  void upsample2x_gpu(const gl::GpuTensor& in, kernels::UpsampleMode mode, gl::GpuTensor& out);
  // weight [outputs, features, 1, 1]; bias (outputs floats) may be null.
  void linear_gpu(const gl::GpuTensor& in, const gl::GpuTensor& weight, const gl::Buffer* bias, bool relu,
                  gl::GpuTensor& out);
  void concat_channels_gpu(const gl::GpuTensor& a, const gl::GpuTensor& b, gl::GpuTensor& out);

 private:
  void dispatch_max_pool(const gl::Buffer& in, const Shape& s, const kernels::Pool2dParams& p, gl::Buffer& out,
                         const Shape& o);
  void dispatch_avg_pool(const gl::Buffer& in, const Shape& s, gl::Buffer& out);
  void dispatch_upsample(const gl::Buffer& in, const Shape& s, kernels::UpsampleMode mode, gl::Buffer& out);
  void dispatch_linear(const gl::Buffer& in, int n, int features, const gl::Buffer& weight, int outputs,
                       const gl::Buffer* bias, bool relu, gl::Buffer& out);
  void dispatch_concat(const gl::Buffer& a, const Shape& sa, const gl::Buffer& b, int cb, gl::Buffer& out);
  ComputeDevice device_;
  gl::Buffer a_, b_, c_, d_, none_;
  std::vector<float> cpu_scratch_;  // the CPU pooling's and upsampling's row buffers
};

}  // namespace hoplan::ops
