#include "host/ops/collision_ops.h"
#include "host/ops/raster_op.h"

#include <cmath>
#include <cstring>
#include <span>
#include <stdexcept>

#include "kernels/group_conv.h"
#include "kernels/merge_occupancy.h"

namespace hoplan::ops {
void CollisionOps::check_merge(const Tensor& agent, const Tensor& st, const Tensor& drivable) {
  const Shape plane{1, 1, agent.shape()[2], agent.shape()[3]};
  if (agent.shape()[0] != 1 || st.shape() != plane || drivable.shape() != plane) {
    Tensor probe(agent.shape());
    kernels::merge_occupancy_cpu(agent.view(), st.view(), drivable.view(), probe.view());  // throws the message
  }
}

void CollisionOps::gl_merge(const Tensor& agent, const Tensor& st, const Tensor& drivable, gl::Buffer& out) {
  check_merge(agent, st, drivable);
  a_.assign(agent.data(), agent.size() * 4);
  b_.assign(st.data(), st.size() * 4);
  c_.assign(drivable.data(), drivable.size() * 4);
  gl_merge(a_, b_, c_, agent.shape(), out);
}

void CollisionOps::gl_merge(const gl::Buffer& agent, const gl::Buffer& st, const gl::Buffer& drivable, const Shape& shape, gl::Buffer& out) {
  gl::Runtime& rt = device_.runtime();
  const int plane_size = shape[2] * shape[3];
  out.reserve(shape_count(shape) * 4);
  const gl::Program& prog = rt.programs().get("merge_occupancy", {std::min(256, rt.limits().max_workgroup_invocations), 1, 1});
  rt.use(prog, {&agent, &st, &drivable, &out});
  gl::api().Uniform1i(prog.uniform("u_plane"), plane_size);
  gl::api().Uniform1i(prog.uniform("u_steps"), shape[1]);
  rt.dispatch(prog, {plane_size, shape[1], 1});
}

void CollisionOps::gl_place(const gl::Buffer& occupancy, const Shape& occ_shape, kernels::GridOffset offset, float cut,
                            const gl::Buffer* tracked, const Shape& out_shape, gl::Buffer& out) {
  if (occupancy.bytes() < shape_count(occ_shape) * 4 || (tracked && tracked->bytes() < shape_count(out_shape) * 4))
    throw std::invalid_argument("place_occupancy: a device buffer is smaller than its shape");
  gl::Runtime& rt = device_.runtime();
  const int plane_size = out_shape[2] * out_shape[3];
  out.reserve(shape_count(out_shape) * 4);
  const gl::Program& prog = rt.programs().get("place_occupancy", {std::min(256, rt.limits().max_workgroup_invocations), 1, 1});
  // Without tracked agents the occupancy stands in at binding 1: bound, never read.
  rt.use(prog, {&occupancy, tracked ? tracked : &occupancy, &out});
  gl::Api& gl = gl::api();
  gl.Uniform2i(prog.uniform("u_src"), occ_shape[3], occ_shape[2]);
  gl.Uniform2i(prog.uniform("u_dst"), out_shape[3], out_shape[2]);
  gl.Uniform2i(prog.uniform("u_offset"), offset.rows, offset.cols);
  gl.Uniform1i(prog.uniform("u_steps"), out_shape[1]);
  gl.Uniform1f(prog.uniform("u_cut"), cut);
  gl.Uniform1i(prog.uniform("u_tracked"), tracked ? 1 : 0);
  rt.dispatch(prog, {plane_size, out_shape[1], 1});
}

void CollisionOps::place_occupancy(const Tensor& occupancy, kernels::GridOffset offset, float cut, const Tensor* tracked, Tensor& out) {
  const kernels::ConstTensorViewF tracked_view = tracked ? tracked->view() : kernels::ConstTensorViewF{};
  if (!device_.uses_gl()) {
    kernels::place_occupancy_cpu(occupancy.view(), offset, cut, tracked ? &tracked_view : nullptr, out.view());
    return;
  }
  kernels::check_place_occupancy(occupancy.shape(), out.shape(), tracked ? &tracked->shape() : nullptr, cut);
  a_.assign(occupancy.data(), occupancy.size() * 4);
  if (tracked) b_.assign(tracked->data(), tracked->size() * 4);
  gl_place(a_, occupancy.shape(), offset, cut, tracked ? &b_ : nullptr, out.shape(), d_);
  d_.download(out.data(), out.size() * 4);
}

void CollisionOps::place_resident(const gl::Buffer& occupancy, const Shape& occ_shape, kernels::GridOffset offset, float cut,
                                  bool with_tracked, const Shape& agent_shape) {
  if (!device_.uses_gl()) throw std::logic_error("place_resident: a device buffer on a CPU device");
  kernels::check_place_occupancy(occ_shape, agent_shape, with_tracked ? &agent_shape : nullptr, cut);
  gl_place(occupancy, occ_shape, offset, cut, with_tracked ? &resident_.tracked : nullptr, agent_shape, resident_.agent);
}

void CollisionOps::merge(const Tensor& agent, const Tensor& st, const Tensor& drivable, Tensor& out) {
  out.resize(agent.shape());
  if (!device_.uses_gl()) {
    kernels::merge_occupancy_cpu(agent.view(), st.view(), drivable.view(), out.view());
    return;
  }
  gl_merge(agent, st, drivable, d_);
  d_.download(out.data(), out.size() * 4);
}

void CollisionOps::gl_footprints(std::span<const double> headings, const kernels::FootprintSpec& spec, gl::Buffer& out, Shape& shape,
                                 std::span<const std::array<std::int32_t, 2>> anchors, gl::BufferRange* anchors_range) {
  kernels::prepare_footprints(headings, spec, footprint_boxes_, footprint_raster_, &prepare_scratch_);
  const kernels::PreparedRaster& p = footprint_raster_;
  const int k = p.grid.rows, steps = p.channels;
  shape = {1, steps, k, k};
  gl::Runtime& rt = device_.runtime();
  const int local = std::min(256, rt.limits().max_workgroup_invocations);
  if (k * k > 8 * local) throw std::invalid_argument("footprint: kernel of " + std::to_string(k) + " px is too large for the GPU path");
  packed_.clear(rt.ssbo_alignment());
  const RasterParts parts = pack_raster(p, packed_, footprint_primitives_);
  if (anchors_range) *anchors_range = packed_.add_range(footprint_primitives_, std::as_bytes(anchors));
  packed_.send(footprint_primitives_);
  out.reserve(shape_count(shape) * 4);
  const gl::Program& prog =
      rt.programs().get("footprint", {local, 1, 1}, {{"SAMPLES", std::to_string(p.samples_per_axis)}});
  rt.use(prog, {parts.edges, parts.primitives, parts.channel_begin, gl::whole(out)});
  gl::api().Uniform1i(prog.uniform("u_size"), k);
  gl::api().Uniform1i(prog.uniform("u_steps"), steps);
  rt.dispatch(prog, {steps * local, 1, 1});
}

void CollisionOps::footprints(std::span<const double> headings, const kernels::FootprintSpec& spec, Tensor& out) {
  if (!device_.uses_gl()) {
    kernels::prepare_footprints(headings, spec, footprint_boxes_, footprint_raster_, &prepare_scratch_);
    const kernels::PreparedRaster& p = footprint_raster_;
    out.resize({1, p.channels, p.grid.rows, p.grid.rows});
    kernels::footprint_cpu(p, out.view(), &scan_scratch_);
    return;
  }
  Shape shape{};
  gl_footprints(headings, spec, d_, shape);
  out.resize(shape);
  d_.download(out.data(), out.size() * 4);
}

void CollisionOps::gl_group_conv_upload(const Tensor& in, const Tensor& kern) {
  a_.assign(in.data(), in.size() * 4);
  b_.assign(kern.data(), kern.size() * 4);
  c_.reserve(in.size() * 4);
}

void CollisionOps::gl_group_conv(const gl::Buffer& in, const gl::Buffer& kern, std::array<int, 4> s, int ksize, gl::Buffer& out) {
  gl::Runtime& rt = device_.runtime();
  out.reserve(shape_count(s) * 4);
  const gl::Program& prog = rt.programs().get("group_conv", rt.local_size_2d(16), {{"KSIZE", std::to_string(ksize)}});
  rt.use(prog, {&in, &kern, &out});
  gl::api().Uniform2i(prog.uniform("u_size"), s[3], s[2]);
  gl::api().Uniform1i(prog.uniform("u_steps"), s[1]);
  rt.dispatch(prog, {s[3], s[2], s[1]});
}

void CollisionOps::gl_group_conv_dispatch(std::array<int, 4> s, int ksize) { gl_group_conv(a_, b_, s, ksize, c_); }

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

CollisionOps::SelectSlot CollisionOps::select_slot(std::size_t base, int steps, int count, const kernels::GridSpec& grid) const {
  const std::size_t align = device_.runtime().ssbo_alignment();
  const std::size_t list = static_cast<std::size_t>(std::max(steps, 1)) * static_cast<std::size_t>(std::max(count, 1)) * 4;
  SelectSlot s;
  s.steps = steps;
  s.count = count;
  s.grid = grid;
  s.index = {&select_out_, gl::aligned_offset(base, align), list};
  s.value = {&select_out_, gl::aligned_offset(s.index.offset + list, align), list};
  s.counts = {&select_out_, gl::aligned_offset(s.value.offset + list, align), static_cast<std::size_t>(std::max(steps, 1)) * 4};
  return s;
}

void CollisionOps::gl_select_dispatch(const gl::Buffer& map, const gl::BufferRange& anchors, int mode, float threshold, const SelectSlot& slot) {
  gl::Runtime& rt = device_.runtime();
  if (select_out_.bytes() < slot.end()) throw std::logic_error("select: the output buffer was not reserved for this slot");
  const int local = std::min(256, rt.limits().max_workgroup_invocations);
  const gl::Program& prog = rt.programs().get("select_points", {local, 1, 1}, {{"MODE", std::to_string(mode)}});
  rt.use(prog, {gl::whole(map), anchors, slot.index, slot.value, slot.counts});
  gl::api().Uniform2i(prog.uniform("u_size"), slot.grid.cols, slot.grid.rows);
  gl::api().Uniform1i(prog.uniform("u_count"), slot.count);
  if (mode == 0) gl::api().Uniform1f(prog.uniform("u_threshold"), threshold);
  rt.dispatch(prog, {slot.steps * local, 1, 1});
}

void CollisionOps::gl_select_fetch(std::initializer_list<std::pair<const SelectSlot*, kernels::PointSelection*>> slots) {
  std::size_t end = 0;
  for (const auto& [slot, out] : slots) end = std::max(end, slot->end());
  select_host_.resize(end);
  select_out_.download(select_host_.data(), end);  // one read-back for every slot
  for (const auto& [slot, out] : slots) {
    const std::size_t n = static_cast<std::size_t>(slot->steps) * static_cast<std::size_t>(slot->count);
    select_index_.resize(n);
    select_value_.resize(n);
    select_counts_.resize(static_cast<std::size_t>(slot->steps));
    std::memcpy(select_index_.data(), select_host_.data() + slot->index.offset, n * 4);
    std::memcpy(select_value_.data(), select_host_.data() + slot->value.offset, n * 4);
    std::memcpy(select_counts_.data(), select_host_.data() + slot->counts.offset, select_counts_.size() * 4);
    const kernels::GridSpec& grid = slot->grid;
    out->steps = slot->steps;
    out->per_step = slot->count;
    out->counts = select_counts_;
    out->points.assign(n, kernels::SelectedPoint{});
    for (int t = 0; t < slot->steps; ++t) {
      for (int i = 0; i < select_counts_[static_cast<std::size_t>(t)]; ++i) {
        const std::size_t at = static_cast<std::size_t>(t) * slot->count + i;
        const int pixel = select_index_[at];
        out->points[at] = {grid.pixel_center(pixel / grid.cols, pixel % grid.cols), select_value_[at], pixel};
      }
    }
  }
}

void CollisionOps::gl_select(const gl::Buffer& map, const kernels::GridSpec& grid, std::span<const kernels::Vec2> anchors, int steps,
                             int mode, float threshold, int count, kernels::PointSelection& out) {
  const SelectSlot slot = select_slot(0, steps, count, grid);
  select_out_.reserve(slot.end());
  if (mode == 0) {
    const auto& q = quantized(grid, anchors);
    b_.assign(q.data(), q.size() * sizeof(q[0]));
  } else {
    b_.reserve(4);  // bound, never read ("top" has no anchors)
  }
  gl_select_dispatch(map, gl::whole(b_), mode, threshold, slot);
  gl_select_fetch({{&slot, &out}});
}

void CollisionOps::check_nearest(const Shape& map, const kernels::GridSpec& grid, std::size_t anchors, float threshold, int count) {
  if (map[0] != 1 || map[2] != grid.rows || map[3] != grid.cols || anchors != static_cast<std::size_t>(map[1]) || count < 0 ||
      count > kernels::kSelectMaxCount || std::isnan(threshold)) {
    // Validation is the CPU kernel's (shapes, NaN, anchors), run on an empty selection.
    const Tensor probe(map);
    kernels::PointSelection none;
    const std::vector<kernels::Vec2> a(anchors);
    kernels::select_nearest_cpu(probe.view(), grid, a, threshold, count, none);  // throws the message
  }
}

std::vector<std::array<std::int32_t, 2>>& CollisionOps::quantized(const kernels::GridSpec& grid, std::span<const kernels::Vec2> anchors) {
  quantized_.clear();
  for (const auto& a : anchors) quantized_.push_back(kernels::quantize_anchor(grid, a));
  return quantized_;
}

void CollisionOps::select_nearest(const Tensor& map, const kernels::GridSpec& grid,
                                  std::span<const kernels::Vec2> anchors, float threshold, int count,
                                  kernels::PointSelection& out) {
  if (!device_.uses_gl()) {
    kernels::select_nearest_cpu(map.view(), grid, anchors, threshold, count, out, 0, &select_scratch_);
    return;
  }
  check_nearest(map.shape(), grid, anchors.size(), threshold, count);
  kernels::check_finite_map(map.view(), "collision map");
  a_.assign(map.data(), map.size() * 4);
  gl_select(a_, grid, anchors, static_cast<int>(anchors.size()), 0, threshold, count, out);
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
  a_.assign(map.data(), map.size() * 4);
  select_top(a_, map.shape(), grid, count, out);
}

void CollisionOps::select_top(const gl::Buffer& map, const Shape& shape, const kernels::GridSpec& grid, int count,
                              kernels::PointSelection& out) {
  if (!device_.uses_gl()) throw std::logic_error("select_top: a device map on a CPU device");
  check_top(map, shape, grid, count);
  gl_select(map, grid, {}, shape[1], 1, 0.0f, count, out);
}

void CollisionOps::check_top(const gl::Buffer& map, const Shape& shape, const kernels::GridSpec& grid, int count) {
  if (shape[0] != 1 || shape[2] != grid.rows || shape[3] != grid.cols || count < 0 || count > kernels::kSelectMaxCount ||
      map.bytes() < shape_count(shape) * 4) {
    const Tensor probe(shape);
    kernels::PointSelection none;
    kernels::select_top_cpu(probe.view(), grid, count, none);  // throws the message
    throw std::invalid_argument("select_top: the device map holds " + std::to_string(map.bytes()) + " bytes for " + shape_string(shape));
  }
}

void CollisionOps::collision_chain(const Tensor& agent, const Tensor& st, const Tensor& drivable, std::span<const double> headings,
                                   const kernels::FootprintSpec& spec, const kernels::GridSpec& grid,
                                   std::span<const kernels::Vec2> anchors, float threshold, int count, bool read_maps, ChainMaps maps,
                                   kernels::PointSelection& out) {
  if (!device_.uses_gl()) {
    merge(agent, st, drivable, maps.non_drivable);
    footprints(headings, spec, maps.footprints);
    group_conv(maps.non_drivable, maps.footprints, maps.overlap);
    select_nearest(maps.overlap, grid, anchors, threshold, count, out);
    return;
  }
  // The checks the ops make on their host inputs, made here on what goes up: the maps
  // between them never come back to be checked. A finite O_agent, static and drivable map
  // give a finite O_nd and O^ (a max, then a weighted sum with finite footprints).
  check_merge(agent, st, drivable);
  if (headings.size() != static_cast<std::size_t>(agent.shape()[1]))
    throw std::invalid_argument("collision map: " + std::to_string(headings.size()) + " headings for " + std::to_string(agent.shape()[1]) +
                                " occupancy steps");
  check_nearest(agent.shape(), grid, anchors.size(), threshold, count);
  kernels::check_finite_map(agent.view(), "agent occupancy");
  kernels::check_finite_map(st.view(), "static occupancy");
  kernels::check_finite_map(drivable.view(), "drivable map");
  a_.assign(agent.data(), agent.size() * 4);
  b_.assign(st.data(), st.size() * 4);
  c_.assign(drivable.data(), drivable.size() * 4);
  gl_chain(a_, b_, c_, agent.shape(), headings, spec, grid, anchors, threshold, count, read_maps, maps, out, nullptr);
}

void CollisionOps::collision_chain_resident(const Shape& agent_shape, std::span<const double> headings, const kernels::FootprintSpec& spec,
                                            const kernels::GridSpec& grid, std::span<const kernels::Vec2> anchors, float threshold,
                                            int count, bool read_maps, ChainMaps maps, kernels::PointSelection& out, const TopRequest* top) {
  if (!device_.uses_gl()) throw std::logic_error("collision_chain_resident on a CPU device");
  const Shape plane{1, 1, agent_shape[2], agent_shape[3]};
  if (agent_shape[0] != 1 || resident_.agent.bytes() < shape_count(agent_shape) * 4 ||
      resident_.static_occupancy.bytes() < shape_count(plane) * 4 || resident_.drivable.bytes() < shape_count(plane) * 4)
    throw std::invalid_argument("collision map: the resident inputs do not hold agent " + shape_string(agent_shape) +
                                " and two planes of its size");
  if (headings.size() != static_cast<std::size_t>(agent_shape[1]))
    throw std::invalid_argument("collision map: " + std::to_string(headings.size()) + " headings for " + std::to_string(agent_shape[1]) +
                                " occupancy steps");
  check_nearest(agent_shape, grid, anchors.size(), threshold, count);
  // What lies there came from the raster op (validated primitives) and the network's
  // sigmoid; it is not read back to be checked for NaN.
  if (top) check_top(*top->map, top->shape, top->grid, top->count);
  gl_chain(resident_.agent, resident_.static_occupancy, resident_.drivable, agent_shape, headings, spec, grid, anchors, threshold, count,
           read_maps, maps, out, top);
}

void CollisionOps::resident_static_map(const Shape& plane, Tensor& out, bool with_next_points) {
  if (!device_.uses_gl()) throw std::logic_error("resident_static_map on a CPU device");
  if (plane[0] != 1 || plane[1] != 1 || resident_.static_occupancy.bytes() < shape_count(plane) * 4 ||
      resident_.drivable.bytes() < shape_count(plane) * 4)
    throw std::invalid_argument("static map: the resident planes do not hold " + shape_string(plane));
  if (no_agent_.bytes() < shape_count(plane) * 4) {
    no_agent_.reserve(shape_count(plane) * 4);
    no_agent_.fill_zero();
  }
  gl_merge(no_agent_, resident_.static_occupancy, resident_.drivable, plane, e_);
  out.resize(plane);
  if (with_next_points) {
    pending_static_ = {&out, plane};
    return;
  }
  pending_static_ = {};
  e_.download(out.data(), out.size() * 4);
}

void CollisionOps::gl_chain(const gl::Buffer& agent, const gl::Buffer& st, const gl::Buffer& drivable, const Shape& agent_shape,
                            std::span<const double> headings, const kernels::FootprintSpec& spec, const kernels::GridSpec& grid,
                            std::span<const kernels::Vec2> anchors, float threshold, int count, bool read_maps, ChainMaps maps,
                            kernels::PointSelection& out, const TopRequest* top) {
  gl_merge(agent, st, drivable, agent_shape, nd_);
  Shape fp_shape{};
  gl::BufferRange anchor_range;
  gl_footprints(headings, spec, fp_, fp_shape, quantized(grid, anchors), &anchor_range);  // one upload: footprints and anchors
  gl_group_conv(nd_, fp_, agent_shape, fp_shape[2], ov_);
  // The nearest points, the heatmap's top points when asked, and a static map left pending
  // by resident_static_map, read back together: the static plane copied on the device to
  // the front of the selections' buffer.
  const PendingStatic pending = std::exchange(pending_static_, {});
  const std::size_t static_bytes = pending.out ? shape_count(pending.plane) * 4 : 0;
  const SelectSlot nearest = select_slot(static_bytes, agent_shape[1], count, grid);
  const SelectSlot heat = top ? select_slot(nearest.end(), top->shape[1], top->count, top->grid) : SelectSlot{};
  select_out_.reserve(top ? heat.end() : nearest.end());
  if (pending.out) e_.copy_to(select_out_, 0, 0, static_bytes);
  gl_select_dispatch(ov_, anchor_range, 0, threshold, nearest);
  if (top) {
    b_.reserve(4);  // bound, never read ("top" has no anchors)
    gl_select_dispatch(*top->map, gl::whole(b_), 1, 0.0f, heat);
    gl_select_fetch({{&nearest, &out}, {&heat, top->out}});
  } else {
    gl_select_fetch({{&nearest, &out}});
  }
  if (pending.out) {
    pending.out->resize(pending.plane);
    std::memcpy(pending.out->data(), select_host_.data(), static_bytes);
  }
  maps.non_drivable.resize(agent_shape);
  maps.footprints.resize(fp_shape);
  maps.overlap.resize(agent_shape);
  if (read_maps) {
    nd_.download(maps.non_drivable.data(), maps.non_drivable.size() * 4);
    fp_.download(maps.footprints.data(), maps.footprints.size() * 4);
    ov_.download(maps.overlap.data(), maps.overlap.size() * 4);
  }
}

}  // namespace hoplan::ops
