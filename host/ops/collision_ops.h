#pragma once
// The collision-map ops (kernels/merge_occupancy, footprint, group_conv, select_points)
// behind one device switch. Buffers are allocated on first use and reused.
#include <span>

#include "host/gl/buffer.h"
#include "host/ops/device.h"
#include "host/tensor/tensor.h"
#include "kernels/footprint.h"
#include "kernels/group_conv.h"
#include "kernels/select_points.h"

namespace hoplan::ops {

class CollisionOps {
 public:
  explicit CollisionOps(ComputeDevice device) : device_(std::move(device)) {}

  // out [1, T, H, W] = max(agent[t], static, 1 - drivable).
  void merge(const Tensor& agent, const Tensor& static_occupancy, const Tensor& drivable, Tensor& out);
  // out [1, T, K, K]: normalised ego footprints for the headings.
  void footprints(std::span<const double> headings, const kernels::FootprintSpec& spec, Tensor& out);
  // out [1, T, H, W] = per-timestep cross-correlation of in with kernels.
  void group_conv(const Tensor& in, const Tensor& kernels, Tensor& out, int cpu_threads = 0);
  void select_nearest(const Tensor& map, const kernels::GridSpec& grid, std::span<const kernels::Vec2> anchors,
                      float threshold, int count, kernels::PointSelection& out);
  void select_top(const Tensor& map, const kernels::GridSpec& grid, int count, kernels::PointSelection& out);

  const ComputeDevice& device() const { return device_; }
  // For benchmarks: dispatch the group conv on inputs already resident on the GPU.
  void gl_group_conv_upload(const Tensor& in, const Tensor& kernels);
  void gl_group_conv_dispatch(std::array<int, 4> in_shape, int ksize);

 private:
  void gl_select(const Tensor& map, const kernels::GridSpec& grid, const std::vector<std::array<std::int32_t, 2>>& anchors,
                 int mode, float threshold, int count, kernels::PointSelection& out);
  ComputeDevice device_;
  gl::Buffer a_, b_, c_, d_, e_;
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
