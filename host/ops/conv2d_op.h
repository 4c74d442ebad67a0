#pragma once
// The conv2d op on a ComputeDevice (kernels/conv2d.h for the semantics).
#include <span>

#include "host/gl/buffer.h"
#include "host/ops/device.h"
#include "host/tensor/tensor.h"
#include "kernels/conv2d.h"

namespace hoplan::ops {

class Conv2dOp {
 public:
  explicit Conv2dOp(ComputeDevice device) : device_(std::move(device)) {}
  // out is resized to the output shape. bias may be empty, residual null; `packed`
  // (optional, CPU only) are the weights packed once by kernels::conv2d_pack_weights.
  void run(const Tensor& in, const Tensor& weight, std::span<const float> bias, const Tensor* residual,
           const kernels::Conv2dParams& p, Tensor& out, int cpu_threads = 0,
           const kernels::Conv2dPackedWeights* packed = nullptr);

  // conv -> 1x1 tail (kernels::conv2d_with_tail_cpu): fused on the CPU; on GL the two
  // convolutions one after the other.
  void run_with_tail(const Tensor& in, const Tensor& weight, std::span<const float> bias, const kernels::Conv2dParams& p,
                     const Tensor& tail_weight, std::span<const float> tail_bias, const kernels::Conv2dParams& tail_p,
                     Tensor& out, const kernels::Conv2dPackedWeights* packed = nullptr,
                     const kernels::Conv2dPackedWeights* tail_packed = nullptr);

  // conv (-> 1x1 tail, when tail_weight is given) of the bilinear upsample2x of `in`,
  // fused (kernels::conv2d_upsampled_cpu). CPU only: a GL network runs the upsample and the
  // convolutions as their own dispatches on resident tensors.
  void run_upsampled(const Tensor& in, const Tensor& weight, std::span<const float> bias, const kernels::Conv2dParams& p,
                     const Tensor* tail_weight, std::span<const float> tail_bias, const kernels::Conv2dParams& tail_p,
                     Tensor& out, const kernels::Conv2dPackedWeights* packed = nullptr,
                     const kernels::Conv2dPackedWeights* tail_packed = nullptr);

  // GL only, everything resident on the device (no transfers): out is allocated to the
  // output shape. bias may be null, residual null.
  void run_gpu(const gl::GpuTensor& in, const gl::GpuTensor& weight, const gl::Buffer* bias,
               const gl::GpuTensor* residual, const kernels::Conv2dParams& p, gl::GpuTensor& out);

 private:
  void dispatch(const gl::Buffer& in, const Shape& in_shape, const gl::Buffer& weight, const Shape& w_shape,
                const gl::Buffer* bias, const gl::Buffer* residual, const kernels::Conv2dParams& p, gl::Buffer& out,
                const Shape& out_shape);
  ComputeDevice device_;
  kernels::Conv2dScratch scratch_;
  kernels::Conv2dTailScratch tail_scratch_;
  Tensor intermediate_;
  gl::Buffer in_, weight_, bias_, residual_, out_, none_;
};

}  // namespace hoplan::ops
