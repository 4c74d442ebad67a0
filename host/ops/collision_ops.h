#pragma once
// The collision-map ops (kernels/merge_occupancy, footprint, group_conv, select_points)
// behind one device switch. Buffers are allocated on first use and reused.
#include <initializer_list>
#include <span>
#include <utility>

#include "host/gl/buffer.h"
#include "host/ops/device.h"
#include "host/tensor/tensor.h"
#include "kernels/footprint.h"
#include "kernels/group_conv.h"
#include "kernels/place_occupancy.h"
#include "kernels/select_points.h"

namespace hoplan::ops {

class CollisionOps {
 public:
  explicit CollisionOps(ComputeDevice device) : device_(std::move(device)) {}

  // out [1, T, H, W] = max(agent[t], static, 1 - drivable).
  void merge(const Tensor& agent, const Tensor& static_occupancy, const Tensor& drivable, Tensor& out);
  // out [1, T, H, W]: the network's occupancy placed on the collision grid, cut and
  // max-combined with `tracked` (nullptr: none), kernels/place_occupancy.h.
  void place_occupancy(const Tensor& occupancy, kernels::GridOffset offset, float cut, const Tensor* tracked, Tensor& out);
  // out [1, T, K, K]: normalised ego footprints for the headings.
  void footprints(std::span<const double> headings, const kernels::FootprintSpec& spec, Tensor& out);
  // out [1, T, H, W] = per-timestep cross-correlation of in with kernels.
  void group_conv(const Tensor& in, const Tensor& kernels, Tensor& out, int cpu_threads = 0);
  void select_nearest(const Tensor& map, const kernels::GridSpec& grid, std::span<const kernels::Vec2> anchors,
                      float threshold, int count, kernels::PointSelection& out);
  void select_top(const Tensor& map, const kernels::GridSpec& grid, int count, kernels::PointSelection& out);
  // GL only: the same on a map [1, T, H, W] already on the device (the network's heatmap,
  // where its forward left it). Its values are not checked for NaN here: the network's
  // sigmoid of a checked input gives none.
  void select_top(const gl::Buffer& map, const Shape& shape, const kernels::GridSpec& grid, int count, kernels::PointSelection& out);

  // Eq. 1-2 and the collision points in one go: merge -> footprints -> group convolution ->
  // nearest selection. On the GPU each op reads the one before where it lies: the inputs go
  // up once and only the points come back, with the three maps (O_nd, W, O^) read back into
  // their tensors only where `read_maps` asks (they are otherwise resized, their values
  // left as they were). On the CPU the ops run in turn and the maps are always filled.
  struct ChainMaps {
    Tensor& non_drivable;
    Tensor& footprints;
    Tensor& overlap;
  };
  void collision_chain(const Tensor& agent, const Tensor& static_occupancy, const Tensor& drivable, std::span<const double> headings,
                       const kernels::FootprintSpec& spec, const kernels::GridSpec& grid, std::span<const kernels::Vec2> anchors,
                       float threshold, int count, bool read_maps, ChainMaps maps, kernels::PointSelection& out);

  // GL: the chain's inputs where the ops before it leave them on the device: the raster op
  // draws the static and drivable planes (and the tracked agents) into them, and
  // place_resident writes the agent term from the network's occupancy buffer. A planner
  // step then sends up only primitives and reads back only points (docs/planner.md).
  struct Resident {
    gl::Buffer agent, static_occupancy, drivable, tracked;
  };
  Resident& resident() { return resident_; }
  // GL only: place_occupancy from the network's occupancy buffer (shape [1, T, Hs, Ws]) and,
  // with `with_tracked`, resident().tracked [1, T, H, W], into resident().agent.
  void place_resident(const gl::Buffer& occupancy, const Shape& occupancy_shape, kernels::GridOffset offset, float cut, bool with_tracked,
                      const Shape& agent_shape);
  // The heatmap's top points, asked of the chain so that they come back with its points.
  struct TopRequest {
    const gl::Buffer* map = nullptr;  // [shape] on the device (the network's heatmap)
    Shape shape{};
    kernels::GridSpec grid;
    int count = 0;
    kernels::PointSelection* out = nullptr;
  };
  // GL only: collision_chain on resident(): agent [agent_shape], static and drivable
  // [1, 1, H, W]. One upload (the footprints' primitives and the anchors) and one download
  // (the points, with `top`'s as well when given).
  void collision_chain_resident(const Shape& agent_shape, std::span<const double> headings, const kernels::FootprintSpec& spec,
                                const kernels::GridSpec& grid, std::span<const kernels::Vec2> anchors, float threshold, int count,
                                bool read_maps, ChainMaps maps, kernels::PointSelection& out, const TopRequest* top = nullptr);
  // GL only: max(static, 1 - drivable) of resident() (the merge with no agent term), read
  // back into out [1, 1, H, W]: the stop check's map. With `with_next_points` it comes back
  // with the next collision_chain_resident's points, in their read-back (out filled then).
  void resident_static_map(const Shape& plane_shape, Tensor& out, bool with_next_points = false);

  const ComputeDevice& device() const { return device_; }
  // For benchmarks: dispatch the group conv on inputs already resident on the GPU.
  void gl_group_conv_upload(const Tensor& in, const Tensor& kernels);
  void gl_group_conv_dispatch(std::array<int, 4> in_shape, int ksize);

 private:
  // The GL halves of the ops: each writes its output buffer and reads nothing back.
  void gl_merge(const Tensor& agent, const Tensor& static_occupancy, const Tensor& drivable, gl::Buffer& out);
  void gl_merge(const gl::Buffer& agent, const gl::Buffer& static_occupancy, const gl::Buffer& drivable, const Shape& agent_shape,
                gl::Buffer& out);
  void gl_place(const gl::Buffer& occupancy, const Shape& occupancy_shape, kernels::GridOffset offset, float cut, const gl::Buffer* tracked,
                const Shape& out_shape, gl::Buffer& out);
  // The chain after its inputs are on the device.
  void gl_chain(const gl::Buffer& agent, const gl::Buffer& static_occupancy, const gl::Buffer& drivable, const Shape& agent_shape,
                std::span<const double> headings, const kernels::FootprintSpec& spec, const kernels::GridSpec& grid,
                std::span<const kernels::Vec2> anchors, float threshold, int count, bool read_maps, ChainMaps maps,
                kernels::PointSelection& out, const TopRequest* top);
  // With `anchors_range`, `anchors` go up in the same upload as the footprints' primitives.
  void gl_footprints(std::span<const double> headings, const kernels::FootprintSpec& spec, gl::Buffer& out, Shape& shape,
                     std::span<const std::array<std::int32_t, 2>> anchors = {}, gl::BufferRange* anchors_range = nullptr);
  void gl_group_conv(const gl::Buffer& in, const gl::Buffer& kernels, std::array<int, 4> in_shape, int ksize, gl::Buffer& out);
  // A selection's outputs (indices, values, counts) as ranges of select_out_ from `base`.
  struct SelectSlot {
    gl::BufferRange index, value, counts;
    int steps = 0, count = 0;
    kernels::GridSpec grid;
    std::size_t end() const { return counts.offset + counts.bytes; }
  };
  SelectSlot select_slot(std::size_t base, int steps, int count, const kernels::GridSpec& grid) const;
  // Dispatches a selection into its slot (select_out_ already reserved past it); nothing read.
  void gl_select_dispatch(const gl::Buffer& map, const gl::BufferRange& anchors, int mode, float threshold, const SelectSlot& slot);
  // One download of select_out_ up to the last slot, decoded into each slot's selection.
  void gl_select_fetch(std::initializer_list<std::pair<const SelectSlot*, kernels::PointSelection*>> slots);
  // One selection, dispatched and read back (mode 0 uploads the anchors, quantized).
  void gl_select(const gl::Buffer& map, const kernels::GridSpec& grid, std::span<const kernels::Vec2> anchors, int steps, int mode,
                 float threshold, int count, kernels::PointSelection& out);
  static void check_top(const gl::Buffer& map, const Shape& shape, const kernels::GridSpec& grid, int count);
  // The shape rules of each op, checked by its CPU kernel (which throws the message).
  static void check_merge(const Tensor& agent, const Tensor& static_occupancy, const Tensor& drivable);
  static void check_nearest(const Shape& map, const kernels::GridSpec& grid, std::size_t anchors, float threshold, int count);
  std::vector<std::array<std::int32_t, 2>>& quantized(const kernels::GridSpec& grid, std::span<const kernels::Vec2> anchors);
  ComputeDevice device_;
  gl::Buffer a_, b_, c_, d_, e_;
  // The chain's maps on the device: O_nd, W, O^.
  gl::Buffer nd_, fp_, ov_;
  Resident resident_;
  gl::Buffer no_agent_;  // a zero plane: the agent term of resident_static_map
  struct PendingStatic {
    Tensor* out = nullptr;  // resident_static_map's, to fill at the chain's read-back
    Shape plane{};
  } pending_static_;
  // The footprints' edges, primitives and channel ranges in one buffer (one upload), and the
  // selection's indices, values and counts in one (one download).
  gl::PackedUpload packed_;
  gl::Buffer footprint_primitives_, select_out_;
  std::vector<std::byte> select_host_;
  std::vector<std::array<std::int32_t, 2>> quantized_;
  std::vector<int> select_index_, select_counts_;
  std::vector<float> select_value_;
  // The CPU kernels' scratch and the footprints' boxes and prepared raster, kept so that a
  // planner step reuses their storage (tests/planners/test_planner_allocations.cpp).
  kernels::RasterScratch scan_scratch_;
  kernels::RasterPrepareScratch prepare_scratch_;
  kernels::GroupConvScratch group_conv_scratch_;
  kernels::SelectScratch select_scratch_;
  kernels::RasterScene footprint_boxes_;
  kernels::PreparedRaster footprint_raster_;
};

}  // namespace hoplan::ops
