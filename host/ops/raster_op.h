#pragma once
#include <vector>
// The raster op: primitives in metres -> [1, C, rows, cols] float raster, max-combined.
// Setup (validation, transform, clipping, fixed-point snapping) runs once on the host;
// coverage runs on the CPU kernel or the GLSL shader, which agree bit for bit.
#include "host/gl/buffer.h"
#include "host/ops/device.h"
#include "host/tensor/tensor.h"
#include "kernels/raster.h"

namespace hoplan::ops {

// A prepared raster's three arrays (edges, primitives, channel ranges) appended to `upload`,
// as ranges of the buffer `into` that it will be sent to: the raster and footprint shaders'
// first three bindings.
struct RasterParts {
  gl::BufferRange edges, primitives, channel_begin;
};
RasterParts pack_raster(const kernels::PreparedRaster& prepared, gl::PackedUpload& upload, const gl::Buffer& into);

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
  // GL only: several rasters sent up in one upload. stage() prepares one more and returns
  // its index; send_staged() uploads every staged raster's primitives at once;
  // draw_staged(i, out) then draws the i-th into `out` (grown to fit, cleared there).
  // clear_staged() starts the next batch (the storage is kept).
  void clear_staged() { staged_count_ = 0; }
  std::size_t stage(const kernels::RasterScene& scene, const kernels::GridSpec& grid, int channels, kernels::Coverage coverage);
  void send_staged();
  void draw_staged(std::size_t i, gl::Buffer& out);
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
  // Edges, primitives and channel ranges packed into one buffer: one upload.
  void upload_primitives(const kernels::PreparedRaster& prepared);
  using Parts = RasterParts;
  void dispatch(const kernels::PreparedRaster& prepared, const Parts& parts, gl::Buffer& out);
  ComputeDevice device_;
  kernels::PreparedRaster prepared_;  // storage reused between calls
  kernels::RasterScratch scan_scratch_;
  kernels::RasterPrepareScratch prepare_scratch_;
  gl::PackedUpload packed_;
  gl::Buffer primitives_, raster_, staged_primitives_;
  Parts parts_;
  std::vector<kernels::PreparedRaster> staged_;  // [0, staged_count_) in the current batch
  std::vector<Parts> staged_parts_;
  std::size_t staged_count_ = 0;
};

}  // namespace hoplan::ops
