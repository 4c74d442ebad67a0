#include "host/ops/conv2d_op.h"

#include <stdexcept>

namespace hoplan::ops {

void Conv2dOp::run(const Tensor& in, const Tensor& weight, std::span<const float> bias, const Tensor* residual,
                   const kernels::Conv2dParams& p, Tensor& out, int cpu_threads,
                   const kernels::Conv2dPackedWeights* packed) {
  out.resize(kernels::conv2d_output_shape(in.shape(), weight.shape(), p));  // validates the parameters
  const kernels::ConstTensorViewF res_view = residual ? residual->view() : kernels::ConstTensorViewF{};
  if (!device_.uses_gl()) {
    kernels::conv2d_cpu(in.view(), weight.view(), bias, residual ? &res_view : nullptr, p, out.view(), scratch_,
                        cpu_threads, packed);
    return;
  }
  if ((!bias.empty() && static_cast<int>(bias.size()) != weight.shape()[0]) ||
      (residual && residual->shape() != out.shape())) {
    kernels::conv2d_reference_cpu(in.view(), weight.view(), bias, residual ? &res_view : nullptr, p, out.view());  // throws
  }
  in_.assign(in.data(), in.size() * 4);
  weight_.assign(weight.data(), weight.size() * 4);
  if (!bias.empty()) bias_.assign(bias.data(), bias.size() * 4);
  if (residual) residual_.assign(residual->data(), residual->size() * 4);
  out_.reserve(out.size() * 4);
  dispatch(in_, in.shape(), weight_, weight.shape(), bias.empty() ? nullptr : &bias_, residual ? &residual_ : nullptr, p,
           out_, out.shape());
  out_.download(out.data(), out.size() * 4);
}

void Conv2dOp::run_with_tail(const Tensor& in, const Tensor& weight, std::span<const float> bias,
                             const kernels::Conv2dParams& p, const Tensor& tail_weight, std::span<const float> tail_bias,
                             const kernels::Conv2dParams& tail_p, Tensor& out, const kernels::Conv2dPackedWeights* packed,
                             const kernels::Conv2dPackedWeights* tail_packed) {
  if (device_.uses_gl()) {
    run(in, weight, bias, nullptr, p, intermediate_);
    run(intermediate_, tail_weight, tail_bias, nullptr, tail_p, out);
    return;
  }
  const Shape mid = kernels::conv2d_output_shape(in.shape(), weight.shape(), p);
  out.resize(kernels::conv2d_output_shape(mid, tail_weight.shape(), tail_p));
  kernels::conv2d_with_tail_cpu(in.view(), weight.view(), bias, p, {tail_weight.view(), tail_bias, tail_p, tail_packed},
                                out.view(), tail_scratch_, 0, packed);
}

void Conv2dOp::run_upsampled(const Tensor& in, const Tensor& weight, std::span<const float> bias,
                             const kernels::Conv2dParams& p, const Tensor* tail_weight, std::span<const float> tail_bias,
                             const kernels::Conv2dParams& tail_p, Tensor& out, const kernels::Conv2dPackedWeights* packed,
                             const kernels::Conv2dPackedWeights* tail_packed) {
  if (device_.uses_gl()) throw std::logic_error("Conv2dOp::run_upsampled is the CPU's fused path; on GL upsample, then run_gpu");
  const Shape& s = in.shape();
  Shape o = kernels::conv2d_output_shape({s[0], s[1], 2 * s[2], 2 * s[3]}, weight.shape(), p);
  if (tail_weight) o = kernels::conv2d_output_shape(o, tail_weight->shape(), tail_p);
  out.resize(o);
  const kernels::Conv2dTail tail = tail_weight ? kernels::Conv2dTail{tail_weight->view(), tail_bias, tail_p, tail_packed}
                                               : kernels::Conv2dTail{};
  kernels::conv2d_upsampled_cpu(in.view(), weight.view(), bias, p, tail_weight ? &tail : nullptr, out.view(), tail_scratch_,
                                0, packed);
}

void Conv2dOp::run_gpu(const gl::GpuTensor& in, const gl::GpuTensor& weight, const gl::Buffer* bias,
                       const gl::GpuTensor* residual, const kernels::Conv2dParams& p, gl::GpuTensor& out) {
  const Shape out_shape = kernels::conv2d_output_shape(in.shape, weight.shape, p);
  if (residual && residual->shape != out_shape) {
    throw std::invalid_argument("conv2d: residual is " + shape_string(residual->shape) + ", expected " +
                                shape_string(out_shape));
  }
  out.allocate(out_shape, gl::DType::F32);
  dispatch(in.buffer, in.shape, weight.buffer, weight.shape, bias, residual ? &residual->buffer : nullptr, p,
           out.buffer, out_shape);
}

void Conv2dOp::dispatch(const gl::Buffer& in, const Shape& i, const gl::Buffer& weight, const Shape& w,
                        const gl::Buffer* bias, const gl::Buffer* residual, const kernels::Conv2dParams& p,
                        gl::Buffer& out, const Shape& o) {
  gl::Runtime& rt = device_.runtime();
  none_.reserve(4);  // bound where there is no bias or residual
  gl::Api& gl = gl::api();
  if (p.groups == 1 && o[1] % 4 == 0) {
    // Register-tiled, one program per kernel size / stride / dilation.
    const gl::Program& prog = rt.programs().get(
        "conv2d_tiled", rt.local_size_2d(8),
        {{"KH", std::to_string(w[2])}, {"KW", std::to_string(w[3])}, {"SH", std::to_string(p.stride_h)},
         {"SW", std::to_string(p.stride_w)}, {"DH", std::to_string(p.dilation_h)}, {"DW", std::to_string(p.dilation_w)}});
    rt.use(prog, {&in, &weight, bias ? bias : &none_, residual ? residual : &none_, &out});
    gl.Uniform4i(prog.uniform("u_in"), i[0], i[1], i[2], i[3]);
    gl.Uniform4i(prog.uniform("u_out"), o[0], o[1], o[2], o[3]);
    gl.Uniform2i(prog.uniform("u_pad"), p.pad_h, p.pad_w);
    gl.Uniform4i(prog.uniform("u_flags"), bias ? 1 : 0, residual ? 1 : 0, p.relu ? 1 : 0, p.sigmoid ? 1 : 0);
    rt.dispatch(prog, {(o[3] + 3) / 4, o[2], o[0] * (o[1] / 4)});
    return;
  }
  const gl::Program& prog = rt.programs().get("conv2d", rt.local_size_2d(16));
  rt.use(prog, {&in, &weight, bias ? bias : &none_, residual ? residual : &none_, &out});
  gl.Uniform4i(prog.uniform("u_in"), i[0], i[1], i[2], i[3]);
  gl.Uniform4i(prog.uniform("u_out"), o[0], o[1], o[2], o[3]);
  gl.Uniform2i(prog.uniform("u_kernel"), w[2], w[3]);
  gl.Uniform2i(prog.uniform("u_stride"), p.stride_h, p.stride_w);
  gl.Uniform2i(prog.uniform("u_pad"), p.pad_h, p.pad_w);
  gl.Uniform2i(prog.uniform("u_dilation"), p.dilation_h, p.dilation_w);
  gl.Uniform1i(prog.uniform("u_groups"), p.groups);
  gl.Uniform4i(prog.uniform("u_flags"), bias ? 1 : 0, residual ? 1 : 0, p.relu ? 1 : 0, p.sigmoid ? 1 : 0);
  rt.dispatch(prog, {o[3], o[2], o[0] * o[1]});
}

}  // namespace hoplan::ops
