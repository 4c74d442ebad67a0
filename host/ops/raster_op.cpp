#include "host/ops/raster_op.h"

#include <algorithm>
#include <span>
#include <stdexcept>
#include <string>

namespace hoplan::ops {

void RasterOp::run(const kernels::RasterScene& scene, const kernels::GridSpec& grid, int channels,
                   kernels::Coverage coverage, Tensor& out) {
  kernels::prepare_raster(scene, grid, channels, coverage, prepared_, &prepare_scratch_);
  out.resize({1, channels, grid.rows, grid.cols});
  if (!device_.uses_gl()) {
    out.fill(0.0f);
    kernels::rasterize_cpu(prepared_, out.view(), &scan_scratch_);
    return;
  }
  gl_upload(prepared_, true);  // cleared on the device: no zeros go up
  gl_dispatch(prepared_);
  gl_download(out);
}

void RasterOp::run_on_device(const kernels::RasterScene& scene, const kernels::GridSpec& grid, int channels, kernels::Coverage coverage,
                             gl::Buffer& out) {
  if (!device_.uses_gl()) throw std::logic_error("RasterOp::run_on_device on a CPU device");
  kernels::prepare_raster(scene, grid, channels, coverage, prepared_, &prepare_scratch_);
  upload_primitives(prepared_);
  const std::size_t bytes = static_cast<std::size_t>(channels) * grid.rows * grid.cols * sizeof(float);
  out.reserve(bytes);
  out.fill_zero(0, bytes);
  gl_dispatch(prepared_, out);
}

void RasterOp::run_prepared(const kernels::PreparedRaster& prepared, Tensor& out) {
  const Shape want{1, prepared.channels, prepared.grid.rows, prepared.grid.cols};
  if (out.shape() != want) {
    throw std::invalid_argument("raster output is " + shape_string(out.shape()) + ", expected " + shape_string(want));
  }
  if (!device_.uses_gl()) {
    kernels::rasterize_cpu(prepared, out.view(), &scan_scratch_);
    return;
  }
  gl_upload(prepared, false);
  raster_.upload(out.data(), out.size() * sizeof(float));
  gl_dispatch(prepared);
  gl_download(out);
}

RasterParts pack_raster(const kernels::PreparedRaster& p, gl::PackedUpload& upload, const gl::Buffer& into) {
  return {upload.add_range(into, std::as_bytes(std::span(p.edges))), upload.add_range(into, std::as_bytes(std::span(p.primitives))),
          upload.add_range(into, std::as_bytes(std::span(p.channel_begin)))};
}

void RasterOp::upload_primitives(const kernels::PreparedRaster& p) {
  packed_.clear(device_.runtime().ssbo_alignment());
  parts_ = pack_raster(p, packed_, primitives_);
  packed_.send(primitives_);
}

std::size_t RasterOp::stage(const kernels::RasterScene& scene, const kernels::GridSpec& grid, int channels, kernels::Coverage coverage) {
  if (!device_.uses_gl()) throw std::logic_error("RasterOp::stage on a CPU device");
  if (staged_count_ == staged_.size()) staged_.emplace_back();
  kernels::prepare_raster(scene, grid, channels, coverage, staged_[staged_count_], &prepare_scratch_);
  return staged_count_++;
}

void RasterOp::send_staged() {
  packed_.clear(device_.runtime().ssbo_alignment());
  staged_parts_.resize(staged_count_);
  for (std::size_t i = 0; i < staged_count_; ++i) staged_parts_[i] = pack_raster(staged_[i], packed_, staged_primitives_);
  packed_.send(staged_primitives_);
}

void RasterOp::draw_staged(std::size_t i, gl::Buffer& out) {
  if (i >= staged_count_ || i >= staged_parts_.size()) throw std::logic_error("RasterOp::draw_staged: raster " + std::to_string(i) + " not staged and sent");
  const kernels::PreparedRaster& p = staged_[i];
  const std::size_t bytes = static_cast<std::size_t>(p.channels) * p.grid.rows * p.grid.cols * sizeof(float);
  out.reserve(bytes);
  out.fill_zero(0, bytes);
  dispatch(p, staged_parts_[i], out);
}

void RasterOp::gl_upload(const kernels::PreparedRaster& p, bool clear_output) {
  upload_primitives(p);
  raster_.reserve(static_cast<std::size_t>(p.channels) * p.grid.rows * p.grid.cols * sizeof(float));
  if (clear_output) raster_.fill_zero();
}

void RasterOp::gl_dispatch(const kernels::PreparedRaster& p) { gl_dispatch(p, raster_); }

void RasterOp::gl_dispatch(const kernels::PreparedRaster& p, gl::Buffer& out) { dispatch(p, parts_, out); }

void RasterOp::dispatch(const kernels::PreparedRaster& p, const Parts& parts, gl::Buffer& out) {
  gl::Runtime& rt = device_.runtime();
  const gl::Program& prog =
      rt.programs().get("raster", rt.local_size_2d(16), {{"SAMPLES", std::to_string(p.samples_per_axis)}});
  rt.use(prog, {parts.edges, parts.primitives, parts.channel_begin, gl::whole(out)});
  gl::Api& gl = gl::api();
  gl.Uniform2i(prog.uniform("u_size"), p.grid.cols, p.grid.rows);
  gl.Uniform1i(prog.uniform("u_channels"), p.channels);
  gl.Uniform1f(prog.uniform("u_inv_samples2"), 1.0f / static_cast<float>(p.samples_per_axis * p.samples_per_axis));
  rt.dispatch(prog, {p.grid.cols, p.grid.rows, p.channels});
}

void RasterOp::gl_download(Tensor& out) const { raster_.download(out.data(), out.size() * sizeof(float)); }

}  // namespace hoplan::ops
