#pragma once
// BEV rasterization: the CPU reference kernel (shaders/raster.comp is its GPU twin).
//
// Primitives (filled polygons, polylines with a width, oriented boxes) each carry a
// channel and a value; within a channel, values combine by max (with whatever the
// output already holds, so a raster can be built in several calls).
//
// Exactness. CPU and GPU agree bit for bit because everything that involves rounding
// happens once, on the host, in `prepare_raster`:
//   1. metres -> pixel space with the grid transform (kernels/grid.h), in double;
//   2. polylines and boxes become closed contours (polylines: one rectangle per segment,
//      extended by half the width at interior joins so corners are filled, all of one
//      orientation, so their union is exact);
//   3. contours are clipped to the grid plus a guard band (this is what makes very large
//      coordinates safe), then snapped to a fixed-point grid of 1/256 pixel.
// Coverage is then decided per sample point with integer arithmetic only (see
// `sample_winding`): a sample is inside when the nonzero winding number of the
// primitive's edges around it is not zero. Sample points lie on the same fixed-point
// grid, and ties follow the top-left rule: a sample exactly on an edge belongs to the
// primitive on the edge's right (in pixel space) or below it, so two primitives that
// share an edge never both cover a sample on it, and a rectangle [u0,u1) x [v0,v1)
// covers exactly the samples inside that half-open box.
//
// Coverage modes: hard (one sample at each pixel centre) and anti-aliased (s x s
// samples at the centres of an s x s subdivision of the pixel, s in {2, 4}); the value
// written is value * (inside samples / s^2), exact in float since s^2 is a power of 2.
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "kernels/grid.h"
#include "kernels/scratch.h"
#include "kernels/tensor_view.h"

namespace hoplan::kernels {

struct RasterPolygon {
  std::vector<Vec2> points;  // closed implicitly; either winding; concave allowed
  int channel = 0;
  float value = 1.0f;
};

struct RasterPolyline {
  std::vector<Vec2> points;
  double width = 0.5;  // metres; butt ends, joins filled (see prepare_raster)
  int channel = 0;
  float value = 1.0f;
};

struct RasterBox {
  Vec2 center;           // geometric centre, metres
  double heading = 0.0;  // radians, of the length axis, counter-clockwise from +x
  double length = 0.0;   // along heading, metres
  double width = 0.0;
  int channel = 0;
  float value = 1.0f;
};

struct RasterScene {
  std::vector<RasterPolygon> polygons;
  std::vector<RasterPolyline> polylines;
  std::vector<RasterBox> boxes;
  void clear() {
    polygons.clear();
    polylines.clear();
    boxes.clear();
  }
  // Empties the scene but keeps its point lists' storage for take_points(): a scene built
  // again every step (the planner's, the loader's) then allocates nothing once it has held
  // its largest view. The kernels never read the spares.
  void recycle() {
    for (auto& p : polygons) give_back(std::move(p.points));
    for (auto& l : polylines) give_back(std::move(l.points));
    clear();
  }
  // An empty point list, with an earlier list's storage when there is one.
  std::vector<Vec2> take_points() {
    if (spare_points.empty()) return {};
    std::vector<Vec2> v = std::move(spare_points.back());
    spare_points.pop_back();
    return v;
  }
  void give_back(std::vector<Vec2>&& points) {
    points.clear();
    spare_points.push_back(std::move(points));
  }
  std::vector<std::vector<Vec2>> spare_points;
};

enum class Coverage : int { Hard = 1, AntiAlias2 = 2, AntiAlias4 = 4 };

// Fixed point: 8 fractional bits of a pixel.
inline constexpr int kSubpixelBits = 8;
inline constexpr std::int32_t kSubpixelOne = 1 << kSubpixelBits;
// Guard band around the grid, in pixels, that contours are clipped to.
inline constexpr int kGuardBandPx = 2;
// Largest grid side: keeps fixed-point differences below 2^23, products below 2^46.
inline constexpr int kMaxGridSide = 16384;
// Largest |pixel coordinate| accepted before clipping (beyond it, a clear error).
inline constexpr double kMaxPixelCoordinate = 1e12;

// One directed edge of a closed contour, in fixed-point pixel space. Horizontal edges
// are dropped in setup since they never change the winding number.
struct RasterEdge {
  std::int32_t u0, v0, u1, v1;
};

// Layout matches the std430 struct in shaders/common/raster_types.glsl.
struct RasterPrimitive {
  std::int32_t channel;
  std::int32_t first_edge;
  std::int32_t edge_count;
  float value;
  std::int32_t col0, row0, col1, row1;  // inclusive pixel bounds, clamped to the grid
};
static_assert(sizeof(RasterPrimitive) == 32);
static_assert(sizeof(RasterEdge) == 16);

// What both devices consume: primitives sorted by channel, with their edges.
struct PreparedRaster {
  GridSpec grid;
  int channels = 0;
  int samples_per_axis = 1;
  std::vector<RasterEdge> edges;
  std::vector<RasterPrimitive> primitives;
  std::vector<std::int32_t> channel_begin;  // channels + 1 offsets into primitives
  // CPU only (never uploaded), one per edge, or empty: kPieces on a primitive's first edge
  // when the primitive is a union of convex pieces wound one way (a polyline's quads),
  // kPieceEnd on each piece's last edge. In hard mode the CPU scan covers such a primitive
  // piece by piece, which is exact there: a sample is inside the union if and only if it
  // is inside one of its pieces.
  std::vector<std::uint8_t> edge_flags;
  static constexpr std::uint8_t kPieceEnd = 1, kPieces = 2;
};

// Thrown for NaN/Inf coordinates, bad channels, negative sizes or out-of-range
// coordinates; the message names the primitive kind, index and field.
class RasterInputError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

// Setup's working buffers (a primitive's contour, the clipper's pieces), owned by the
// caller and reused between calls (none allocated once warm). One per thread.
struct RasterPrepareBuffers;
using RasterPrepareScratch = KernelScratch<RasterPrepareBuffers>;

// Setup: validate, transform, clip and snap. Reuses `out`'s storage; without `scratch`,
// the working buffers are allocated for this call.
void prepare_raster(const RasterScene& scene, const GridSpec& grid, int channels, Coverage coverage,
                    PreparedRaster& out, RasterPrepareScratch* scratch = nullptr);
PreparedRaster prepare_raster(const RasterScene& scene, const GridSpec& grid, int channels,
                              Coverage coverage);

// The coverage predicate, the spec both kernels implement: nonzero winding number of
// primitive `p` at fixed-point sample (su, sv). Used directly by tests.
int sample_winding(const PreparedRaster& prepared, const RasterPrimitive& p, std::int64_t su,
                   std::int64_t sv);

// Fixed-point position of sample `i` (0..s-1) of pixel index `pixel` along one axis.
inline std::int64_t sample_position(int pixel, int i, int samples_per_axis) {
  const std::int64_t step = kSubpixelOne / samples_per_axis;
  return static_cast<std::int64_t>(pixel) * kSubpixelOne + step * i + step / 2;
}

// The CPU scan's working buffers, owned by the caller and reused between calls (none
// allocated once warm). One per thread.
struct RasterScanBuffers;
using RasterScratch = KernelScratch<RasterScanBuffers>;

// The CPU kernel: scanline conversion with each edge's exact crossings per sample row, max-combined
// into `out` (shape [1, channels, rows, cols]). Single-threaded by design: one scene
// is a fraction of a millisecond, and callers parallelise over scenes. Without
// `scratch`, the buffers are allocated for this call.
void rasterize_cpu(const PreparedRaster& prepared, TensorViewF out, RasterScratch* scratch = nullptr);

// Per-sample brute force of the same predicate (slow; the tests' oracle).
void rasterize_cpu_bruteforce(const PreparedRaster& prepared, TensorViewF out);

}  // namespace hoplan::kernels
