#pragma once
// Step 2 of the collision map: the ego footprint kernel W(psi_t) for each timestep.
//
// A K x K grid (K odd) of the raster's resolution whose centre pixel's centre is the
// ego rear axle; the ego rectangle drawn at heading psi_t (radians, ego frame, x
// forward, counter-clockwise) with anti-aliased coverage (4 x 4 samples) through the
// raster kernel, so the pixel <-> metre transform is kernels/grid.h's, and normalised
// to sum 1 so that conv(W, O) is the fraction of the footprint that overlaps O.
#include <span>

#include "kernels/raster.h"

namespace hoplan::kernels {

struct FootprintSpec {
  double front_length = 0;  // rear axle -> front bumper, metres
  double rear_length = 0;   // rear axle -> rear bumper
  double width = 0;
  double resolution = 0.5;  // metres per pixel, the map's
  int size = 0;             // K, odd; 0 = footprint_size()
  Coverage coverage = Coverage::AntiAlias4;
};

// Smallest odd K that holds the rectangle at any heading: 2 * ceil(r / res) + 1 with r
// the largest rear-axle-to-corner distance (19 for the Pacifica at 0.5 m/px).
int footprint_size(const FootprintSpec& spec);

// The T boxes as a prepared raster with one channel per timestep, on the K x K grid.
// Throws RasterInputError for NaN headings or an even or non-positive K.
PreparedRaster prepare_footprints(std::span<const double> headings, const FootprintSpec& spec);
// The same into `out`, with `scene` as the boxes' scratch and `scratch` as setup's (both
// optional to keep; with them, nothing is allocated once warm).
void prepare_footprints(std::span<const double> headings, const FootprintSpec& spec, RasterScene& scene,
                        PreparedRaster& out, RasterPrepareScratch* scratch = nullptr);

// out [1, T, K, K]: coverage / total coverage per timestep (all zero if nothing is covered).
void footprint_cpu(const PreparedRaster& prepared, TensorViewF out, RasterScratch* scratch = nullptr);

}  // namespace hoplan::kernels
