#include "host/ops/nn_ops.h"

#include <stdexcept>

#include "kernels/activation.h"
#include "kernels/concat.h"
#include "kernels/linear.h"

namespace hoplan::ops {

void NnOps::max_pool2d(const Tensor& in, const kernels::Pool2dParams& p, Tensor& out) {
  out.resize(kernels::max_pool2d_output_shape(in.shape(), p));
  if (!device_.uses_gl()) return kernels::max_pool2d_cpu(in.view(), p, out.view(), 0, &cpu_scratch_);
  a_.assign(in.data(), in.size() * 4);
  b_.reserve(out.size() * 4);
  dispatch_max_pool(a_, in.shape(), p, b_, out.shape());
  b_.download(out.data(), out.size() * 4);
}

void NnOps::max_pool2d_gpu(const gl::GpuTensor& in, const kernels::Pool2dParams& p, gl::GpuTensor& out) {
  out.allocate(kernels::max_pool2d_output_shape(in.shape, p), gl::DType::F32);
  dispatch_max_pool(in.buffer, in.shape, p, out.buffer, out.shape);
}

void NnOps::dispatch_max_pool(const gl::Buffer& in, const Shape& s, const kernels::Pool2dParams& p, gl::Buffer& out,
                              const Shape& o) {
  gl::Runtime& rt = device_.runtime();
  const gl::Program& prog = rt.programs().get("pool2d_max", rt.local_size_2d(16));
  rt.use(prog, {&in, &out});
  gl::api().Uniform3i(prog.uniform("u_in"), s[0] * s[1], s[2], s[3]);
  gl::api().Uniform2i(prog.uniform("u_out"), o[2], o[3]);
  gl::api().Uniform3i(prog.uniform("u_pool"), p.kernel, p.stride, p.pad);
  rt.dispatch(prog, {o[3], o[2], s[0] * s[1]});
}

void NnOps::global_avg_pool(const Tensor& in, Tensor& out) {
  const Shape& s = in.shape();
  out.resize({s[0], s[1], 1, 1});
  if (!device_.uses_gl()) return kernels::global_avg_pool_cpu(in.view(), out.view());
  a_.assign(in.data(), in.size() * 4);
  b_.reserve(out.size() * 4);
  dispatch_avg_pool(a_, s, b_);
  b_.download(out.data(), out.size() * 4);
}

void NnOps::global_avg_pool_gpu(const gl::GpuTensor& in, gl::GpuTensor& out) {
  out.allocate({in.shape[0], in.shape[1], 1, 1}, gl::DType::F32);
  dispatch_avg_pool(in.buffer, in.shape, out.buffer);
}

void NnOps::dispatch_avg_pool(const gl::Buffer& in, const Shape& s, gl::Buffer& out) {
  gl::Runtime& rt = device_.runtime();
  int local = 256;
  while (local > rt.limits().max_workgroup_invocations) local /= 2;  // a power of two for the tree
  const gl::Program& prog = rt.programs().get("pool2d_global_avg", {local, 1, 1});
  rt.use(prog, {&in, &out});
  gl::api().Uniform1i(prog.uniform("u_plane"), s[2] * s[3]);
  rt.dispatch(prog, {s[0] * s[1] * local, 1, 1});
}

void NnOps::upsample2x(const Tensor& in, kernels::UpsampleMode mode, Tensor& out) {
  const Shape& s = in.shape();
  out.resize({s[0], s[1], 2 * s[2], 2 * s[3]});
  if (!device_.uses_gl()) return kernels::upsample2x_cpu(in.view(), mode, out.view(), 0, &cpu_scratch_);
  a_.assign(in.data(), in.size() * 4);
  b_.reserve(out.size() * 4);
  dispatch_upsample(a_, s, mode, b_);
  b_.download(out.data(), out.size() * 4);
}

void NnOps::upsample2x_gpu(const gl::GpuTensor& in, kernels::UpsampleMode mode, gl::GpuTensor& out) {
  const Shape& s = in.shape;
  out.allocate({s[0], s[1], 2 * s[2], 2 * s[3]}, gl::DType::F32);
  dispatch_upsample(in.buffer, s, mode, out.buffer);
}

void NnOps::dispatch_upsample(const gl::Buffer& in, const Shape& s, kernels::UpsampleMode mode, gl::Buffer& out) {
  gl::Runtime& rt = device_.runtime();
  const gl::Program& prog =
      rt.programs().get("upsample2x", rt.local_size_2d(16), {{"MODE", std::to_string(static_cast<int>(mode))}});
  rt.use(prog, {&in, &out});
  gl::api().Uniform3i(prog.uniform("u_in"), s[0] * s[1], s[2], s[3]);
  rt.dispatch(prog, {2 * s[3], 2 * s[2], s[0] * s[1]});
}

void NnOps::linear(const Tensor& in, const Tensor& weight, std::span<const float> bias, bool relu, Tensor& out) {
  const int n = in.shape()[0], outputs = weight.shape()[0];
  out.resize({n, outputs, 1, 1});
  if (!device_.uses_gl()) return kernels::linear_cpu(in.view(), weight.view(), bias, relu, out.view());
  const int features = in.shape()[1] * in.shape()[2] * in.shape()[3];
  if (static_cast<int>(weight.size()) != outputs * features || (!bias.empty() && static_cast<int>(bias.size()) != outputs)) {
    kernels::linear_cpu(in.view(), weight.view(), bias, relu, out.view());  // throws the message
  }
  a_.assign(in.data(), in.size() * 4);
  b_.assign(weight.data(), weight.size() * 4);
  if (!bias.empty()) c_.assign(bias.data(), bias.size() * 4);
  d_.reserve(out.size() * 4);
  dispatch_linear(a_, n, features, b_, outputs, bias.empty() ? nullptr : &c_, relu, d_);
  d_.download(out.data(), out.size() * 4);
}

void NnOps::linear_gpu(const gl::GpuTensor& in, const gl::GpuTensor& weight, const gl::Buffer* bias, bool relu,
                       gl::GpuTensor& out) {
  const int n = in.shape[0], outputs = weight.shape[0];
  const int features = in.shape[1] * in.shape[2] * in.shape[3];
  if (weight.shape[1] * weight.shape[2] * weight.shape[3] != features) {
    throw std::invalid_argument("linear: weight " + shape_string(weight.shape) + " does not take input " +
                                shape_string(in.shape));
  }
  out.allocate({n, outputs, 1, 1}, gl::DType::F32);
  dispatch_linear(in.buffer, n, features, weight.buffer, outputs, bias, relu, out.buffer);
}

void NnOps::dispatch_linear(const gl::Buffer& in, int n, int features, const gl::Buffer& weight, int outputs,
                            const gl::Buffer* bias, bool relu, gl::Buffer& out) {
  gl::Runtime& rt = device_.runtime();
  none_.reserve(4);
  const gl::Program& prog = rt.programs().get("linear", {std::min(64, rt.limits().max_workgroup_invocations), 1, 1});
  rt.use(prog, {&in, &weight, bias ? bias : &none_, &out});
  gl::api().Uniform3i(prog.uniform("u_dims"), n, features, outputs);
  gl::api().Uniform2i(prog.uniform("u_flags"), bias ? 1 : 0, relu ? 1 : 0);
  rt.dispatch(prog, {outputs, n, 1});
}

void NnOps::sigmoid(Tensor& t) {
  if (!device_.uses_gl()) return kernels::sigmoid_cpu(t.storage(), t.storage());
  gl::Runtime& rt = device_.runtime();
  a_.assign(t.data(), t.size() * 4);
  const gl::Program& prog = rt.programs().get("activation_sigmoid", {std::min(256, rt.limits().max_workgroup_invocations), 1, 1});
  rt.use(prog, {&a_});
  gl::api().Uniform1i(prog.uniform("u_count"), static_cast<int>(t.size()));
  rt.dispatch(prog, {static_cast<int>(t.size()), 1, 1});
  a_.download(t.data(), t.size() * 4);
}

void NnOps::concat_channels(const Tensor& a, const Tensor& b, Tensor& out) {
  const Shape& sa = a.shape();
  const Shape& sb = b.shape();
  out.resize({sa[0], sa[1] + sb[1], sa[2], sa[3]});
  if (!device_.uses_gl() || sa[0] != sb[0] || sa[2] != sb[2] || sa[3] != sb[3]) {
    return kernels::concat_channels_cpu(a.view(), b.view(), out.view());  // also the shape check
  }
  a_.assign(a.data(), a.size() * 4);
  b_.assign(b.data(), b.size() * 4);
  c_.reserve(out.size() * 4);
  dispatch_concat(a_, sa, b_, sb[1], c_);
  c_.download(out.data(), out.size() * 4);
}

void NnOps::concat_channels_gpu(const gl::GpuTensor& a, const gl::GpuTensor& b, gl::GpuTensor& out) {
  const Shape& sa = a.shape;
  const Shape& sb = b.shape;
  if (sa[0] != sb[0] || sa[2] != sb[2] || sa[3] != sb[3]) {
    throw std::invalid_argument("concat: " + shape_string(sa) + " and " + shape_string(sb) + " differ beyond channels");
  }
  out.allocate({sa[0], sa[1] + sb[1], sa[2], sa[3]}, gl::DType::F32);
  dispatch_concat(a.buffer, sa, b.buffer, sb[1], out.buffer);
}

void NnOps::dispatch_concat(const gl::Buffer& a, const Shape& sa, const gl::Buffer& b, int cb, gl::Buffer& out) {
  gl::Runtime& rt = device_.runtime();
  const gl::Program& prog = rt.programs().get("concat", {std::min(256, rt.limits().max_workgroup_invocations), 1, 1});
  rt.use(prog, {&a, &b, &out});
  gl::api().Uniform4i(prog.uniform("u_dims"), sa[0], sa[1], cb, sa[2] * sa[3]);
  rt.dispatch(prog, {(sa[1] + cb) * sa[2] * sa[3], sa[0], 1});
}

}  // namespace hoplan::ops
