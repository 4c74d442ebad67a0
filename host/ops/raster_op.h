#pragma once
// The raster op: primitives in metres -> [1, C, rows, cols] float raster, max-combined.
// Setup (validation, transform, clipping, fixed-point snapping) runs once on the host;
// coverage runs on the CPU kernel or the GLSL shader, which agree bit for bit.
#include "host/gl/buffer.h"
#include "host/ops/device.h"
#include "host/tensor/tensor.h"
#include "kernels/raster.h"

namespace hoplan::ops {

class RasterOp {
 public:
  explicit RasterOp(ComputeDevice device) : device_(std::move(device)) {}

  // Rasterizes `scene` into `out` (resized to [1, channels, rows, cols] and cleared).
  void run(const kernels::RasterScene& scene, const kernels::GridSpec& grid, int channels,
           kernels::Coverage coverage, Tensor& out);
  // GL only: the same into a device buffer (grown to fit, cleared there), left on the device
  // for the op that reads it next: only the primitives go up.
  void run_on_device(const kernels::RasterScene& scene, const kernels::GridSpec& grid, int channels, kernels::Coverage coverage,
                     gl::Buffer& out);
  // Same, from an already prepared scene, max-combined into out's current contents.
  void run_prepared(const kernels::PreparedRaster& prepared, Tensor& out);

  // GPU only, for benchmarks: upload, dispatch and leave the result on the device.
  void gl_upload(const kernels::PreparedRaster& prepared, bool clear_output);
  void gl_dispatch(const kernels::PreparedRaster& prepared);
  void gl_dispatch(const kernels::PreparedRaster& prepared, gl::Buffer& out);
  void gl_download(Tensor& out) const;

  const gl::Buffer& gl_raster_buffer() const { return raster_; }
  const ComputeDevice& device() const { return device_; }
  const kernels::PreparedRaster& last_prepared() const { return prepared_; }

 private:
  void upload_primitives(const kernels::PreparedRaster& prepared);  // edges, primitives, channel ranges
  ComputeDevice device_;
  kernels::PreparedRaster prepared_;  // storage reused between calls
  kernels::RasterScratch scan_scratch_;
  kernels::RasterPrepareScratch prepare_scratch_;
  gl::Buffer edges_, prims_, channel_begin_, raster_;
};

}  // namespace hoplan::ops
