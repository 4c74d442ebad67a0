#include "kernels/footprint.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace hoplan::kernels {

int footprint_size(const FootprintSpec& s) {
  const double along = std::max(s.front_length, s.rear_length);
  const double r = std::hypot(along, 0.5 * s.width);
  return 2 * static_cast<int>(std::ceil(r / s.resolution)) + 1;
}

PreparedRaster prepare_footprints(std::span<const double> headings, const FootprintSpec& spec) {
  RasterScene scene;
  PreparedRaster out;
  prepare_footprints(headings, spec, scene, out);
  return out;
}

void prepare_footprints(std::span<const double> headings, const FootprintSpec& spec, RasterScene& scene,
                        PreparedRaster& out, RasterPrepareScratch* scratch) {
  const int k = spec.size > 0 ? spec.size : footprint_size(spec);
  if (k % 2 == 0 || k < 1) throw RasterInputError("footprint: kernel size must be odd and >= 1, got " + std::to_string(k));
  if (headings.empty()) throw RasterInputError("footprint: no headings (T = 0)");
  scene.clear();
  const double centre_offset = 0.5 * (spec.front_length - spec.rear_length);
  for (std::size_t t = 0; t < headings.size(); ++t) {
    const double psi = headings[t];
    if (!std::isfinite(psi)) throw RasterInputError("footprint: heading " + std::to_string(t) + " is NaN or infinite");
    scene.boxes.push_back({{centre_offset * std::cos(psi), centre_offset * std::sin(psi)},
                           psi,
                           spec.front_length + spec.rear_length,
                           spec.width,
                           static_cast<int>(t),
                           1.0f});
  }
  // Odd K and centre (0, 0): the centre pixel's centre is exactly the rear axle.
  const GridSpec grid{k, k, spec.resolution, 0.0, 0.0};
  prepare_raster(scene, grid, static_cast<int>(headings.size()), spec.coverage, out, scratch);
}

void footprint_cpu(const PreparedRaster& prepared, TensorViewF out, RasterScratch* scratch) {
  for (float& v : std::span(out.data, out.size())) v = 0.0f;
  rasterize_cpu(prepared, out, scratch);
  const std::size_t plane = static_cast<std::size_t>(out.h()) * out.w();
  for (int t = 0; t < out.c(); ++t) {
    float* w = out.data + static_cast<std::size_t>(t) * plane;
    // Coverage values are multiples of 1/s^2, so this sum is exact in double.
    double total = 0.0;
    for (std::size_t i = 0; i < plane; ++i) total += w[i];
    if (total == 0.0) continue;
    const float inv = 1.0f / static_cast<float>(total);
    for (std::size_t i = 0; i < plane; ++i) w[i] *= inv;
  }
}

}  // namespace hoplan::kernels
