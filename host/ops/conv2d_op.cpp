#include "host/ops/conv2d_op.h"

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
  gl::Runtime& rt = device_.runtime();
  in_.assign(in.data(), in.size() * 4);
  weight_.assign(weight.data(), weight.size() * 4);
  if (!bias.empty()) bias_.assign(bias.data(), bias.size() * 4);
  else bias_.reserve(4);
  if (residual) residual_.assign(residual->data(), residual->size() * 4);
  else residual_.reserve(4);
  out_.reserve(out.size() * 4);
  const gl::Program& prog = rt.programs().get("conv2d", rt.local_size_2d(16));
  rt.use(prog, {&in_, &weight_, &bias_, &residual_, &out_});
  gl::Api& gl = gl::api();
  const Shape& i = in.shape();
  const Shape& o = out.shape();
  gl.Uniform4i(prog.uniform("u_in"), i[0], i[1], i[2], i[3]);
  gl.Uniform4i(prog.uniform("u_out"), o[0], o[1], o[2], o[3]);
  gl.Uniform2i(prog.uniform("u_kernel"), weight.shape()[2], weight.shape()[3]);
  gl.Uniform2i(prog.uniform("u_stride"), p.stride_h, p.stride_w);
  gl.Uniform2i(prog.uniform("u_pad"), p.pad_h, p.pad_w);
  gl.Uniform2i(prog.uniform("u_dilation"), p.dilation_h, p.dilation_w);
  gl.Uniform1i(prog.uniform("u_groups"), p.groups);
  gl.Uniform4i(prog.uniform("u_flags"), bias.empty() ? 0 : 1, residual ? 1 : 0, p.relu ? 1 : 0, p.sigmoid ? 1 : 0);
  rt.dispatch(prog, {o[3], o[2], o[0] * o[1]});
  out_.download(out.data(), out.size() * 4);
}

}  // namespace hoplan::ops
