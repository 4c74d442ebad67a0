#include "host/ops/collision_ops.h"

#include <cmath>
#include <stdexcept>

#include "kernels/group_conv.h"
#include "kernels/merge_occupancy.h"

namespace hoplan::ops {
void CollisionOps::merge(const Tensor& agent, const Tensor& st, const Tensor& drivable, Tensor& out) {
  out.resize(agent.shape());
  if (!device_.uses_gl()) {
    kernels::merge_occupancy_cpu(agent.view(), st.view(), drivable.view(), out.view());
    return;
  }
  // Shapes are checked by the CPU kernel's rules before touching the GPU.
  const Shape plane{1, 1, agent.shape()[2], agent.shape()[3]};
  if (agent.shape()[0] != 1 || st.shape() != plane || drivable.shape() != plane) {
    kernels::merge_occupancy_cpu(agent.view(), st.view(), drivable.view(), out.view());  // throws the message
  }
  gl::Runtime& rt = device_.runtime();
  a_.assign(agent.data(), agent.size() * 4);
  b_.assign(st.data(), st.size() * 4);
  c_.assign(drivable.data(), drivable.size() * 4);
  d_.reserve(out.size() * 4);
  const gl::Program& prog = rt.programs().get("merge_occupancy", {std::min(256, rt.limits().max_workgroup_invocations), 1, 1});
  rt.use(prog, {&a_, &b_, &c_, &d_});
  const int plane_size = agent.shape()[2] * agent.shape()[3];
  gl::api().Uniform1i(prog.uniform("u_plane"), plane_size);
  gl::api().Uniform1i(prog.uniform("u_steps"), agent.shape()[1]);
  rt.dispatch(prog, {plane_size, agent.shape()[1], 1});
  d_.download(out.data(), out.size() * 4);
}

void CollisionOps::footprints(std::span<const double> headings, const kernels::FootprintSpec& spec, Tensor& out) {
  kernels::prepare_footprints(headings, spec, footprint_boxes_, footprint_raster_, &prepare_scratch_);
  const kernels::PreparedRaster& p = footprint_raster_;
  const int k = p.grid.rows, steps = p.channels;
  out.resize({1, steps, k, k});
  if (!device_.uses_gl()) {
    kernels::footprint_cpu(p, out.view(), &scan_scratch_);
    return;
  }
  gl::Runtime& rt = device_.runtime();
  const int local = std::min(256, rt.limits().max_workgroup_invocations);
  if (k * k > 8 * local) throw std::invalid_argument("footprint: kernel of " + std::to_string(k) + " px is too large for the GPU path");
  a_.assign(p.edges.data(), p.edges.size() * sizeof(kernels::RasterEdge));
  b_.assign(p.primitives.data(), p.primitives.size() * sizeof(kernels::RasterPrimitive));
  c_.assign(p.channel_begin.data(), p.channel_begin.size() * sizeof(std::int32_t));
  d_.reserve(out.size() * 4);
  const gl::Program& prog =
      rt.programs().get("footprint", {local, 1, 1}, {{"SAMPLES", std::to_string(p.samples_per_axis)}});
  rt.use(prog, {&a_, &b_, &c_, &d_});
  gl::api().Uniform1i(prog.uniform("u_size"), k);
  gl::api().Uniform1i(prog.uniform("u_steps"), steps);
  rt.dispatch(prog, {steps * local, 1, 1});
  d_.download(out.data(), out.size() * 4);
}

void CollisionOps::gl_group_conv_upload(const Tensor& in, const Tensor& kern) {
  a_.assign(in.data(), in.size() * 4);
  b_.assign(kern.data(), kern.size() * 4);
  c_.reserve(in.size() * 4);
}

void CollisionOps::gl_group_conv_dispatch(std::array<int, 4> s, int ksize) {
  gl::Runtime& rt = device_.runtime();
  const gl::Program& prog = rt.programs().get("group_conv", rt.local_size_2d(16), {{"KSIZE", std::to_string(ksize)}});
  rt.use(prog, {&a_, &b_, &c_});
  gl::api().Uniform2i(prog.uniform("u_size"), s[3], s[2]);
  gl::api().Uniform1i(prog.uniform("u_steps"), s[1]);
  rt.dispatch(prog, {s[3], s[2], s[1]});
}

void CollisionOps::group_conv(const Tensor& in, const Tensor& kern, Tensor& out, int cpu_threads) {
  out.resize(in.shape());
  if (!device_.uses_gl()) {
    kernels::group_conv_cpu(in.view(), kern.view(), out.view(), cpu_threads, &group_conv_scratch_);
    return;
  }
  const Shape& ks = kern.shape();
  if (in.shape()[0] != 1 || ks[0] != 1 || ks[1] != in.shape()[1] || ks[2] != ks[3] || ks[2] % 2 == 0) {
    kernels::group_conv_cpu(in.view(), kern.view(), out.view(), 1);  // throws the shape message
  }
  gl_group_conv_upload(in, kern);
  gl_group_conv_dispatch(in.shape(), ks[2]);
  c_.download(out.data(), out.size() * 4);
}

void CollisionOps::gl_select(const Tensor& map, const kernels::GridSpec& grid,
                             const std::vector<std::array<std::int32_t, 2>>& anchors, int mode, float threshold,
                             int count, kernels::PointSelection& out) {
  gl::Runtime& rt = device_.runtime();
  const int steps = map.shape()[1];
  a_.assign(map.data(), map.size() * 4);
  b_.assign(anchors.data(), anchors.size() * sizeof(anchors[0]));
  c_.reserve(static_cast<std::size_t>(steps) * std::max(count, 1) * 4);
  d_.reserve(static_cast<std::size_t>(steps) * std::max(count, 1) * 4);
  e_.reserve(static_cast<std::size_t>(steps) * 4);
  const int local = std::min(256, rt.limits().max_workgroup_invocations);
  const gl::Program& prog = rt.programs().get("select_points", {local, 1, 1}, {{"MODE", std::to_string(mode)}});
  rt.use(prog, {&a_, &b_, &c_, &d_, &e_});
  gl::api().Uniform2i(prog.uniform("u_size"), grid.cols, grid.rows);
  gl::api().Uniform1i(prog.uniform("u_count"), count);
  if (mode == 0) gl::api().Uniform1f(prog.uniform("u_threshold"), threshold);
  rt.dispatch(prog, {steps * local, 1, 1});
  std::vector<int> index(static_cast<std::size_t>(steps) * count), counts(static_cast<std::size_t>(steps));
  std::vector<float> value(index.size());
  c_.download(index.data(), index.size() * 4);
  d_.download(value.data(), value.size() * 4);
  e_.download(counts.data(), counts.size() * 4);
  out.steps = steps;
  out.per_step = count;
  out.counts = counts;
  out.points.assign(index.size(), kernels::SelectedPoint{});
  for (int t = 0; t < steps; ++t) {
    for (int i = 0; i < counts[static_cast<std::size_t>(t)]; ++i) {
      const std::size_t at = static_cast<std::size_t>(t) * count + i;
      const int pixel = index[at];
      out.points[at] = {grid.pixel_center(pixel / grid.cols, pixel % grid.cols), value[at], pixel};
    }
  }
}

void CollisionOps::select_nearest(const Tensor& map, const kernels::GridSpec& grid,
                                  std::span<const kernels::Vec2> anchors, float threshold, int count,
                                  kernels::PointSelection& out) {
  if (!device_.uses_gl()) {
    kernels::select_nearest_cpu(map.view(), grid, anchors, threshold, count, out, 0, &select_scratch_);
    return;
  }
  // Validation is the CPU kernel's (shapes, NaN, anchors), run on an empty selection.
  kernels::PointSelection probe;
  if (map.shape()[0] != 1 || map.shape()[2] != grid.rows || map.shape()[3] != grid.cols ||
      static_cast<int>(anchors.size()) != map.shape()[1] || count < 0 || count > kernels::kSelectMaxCount ||
      std::isnan(threshold)) {
    kernels::select_nearest_cpu(map.view(), grid, anchors, threshold, count, probe);  // throws the message
  }
  kernels::check_finite_map(map.view(), "collision map");
  std::vector<std::array<std::int32_t, 2>> q;
  for (const auto& a : anchors) q.push_back(kernels::quantize_anchor(grid, a));
  gl_select(map, grid, q, 0, threshold, count, out);
}

void CollisionOps::select_top(const Tensor& map, const kernels::GridSpec& grid, int count,
                              kernels::PointSelection& out) {
  if (!device_.uses_gl()) {
    kernels::select_top_cpu(map.view(), grid, count, out, 0, &select_scratch_);
    return;
  }
  if (map.shape()[0] != 1 || map.shape()[2] != grid.rows || map.shape()[3] != grid.cols || count < 0 ||
      count > kernels::kSelectMaxCount) {
    kernels::PointSelection probe;
    kernels::select_top_cpu(map.view(), grid, count, probe);  // throws the message
  }
  kernels::check_finite_map(map.view(), "heatmap");
  std::vector<std::array<std::int32_t, 2>> q(static_cast<std::size_t>(map.shape()[1]), {0, 0});
  gl_select(map, grid, q, 1, 0.0f, count, out);
}

}  // namespace hoplan::ops
