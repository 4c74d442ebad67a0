#pragma once
// Step 1 of the paper: the 6-channel bird's-eye raster of a scene at one instant, in
// the ego frame (docs/conventions.md), built from the scene model through the raster kernel
// (CPU or GLSL). The same code serves training and planning.
//
// Channels, as rasterized (max-combined):
//   0 ego footprint (Pacifica box) at t0, 1.0
//   1 other objects' boxes: agents with 2 s of history at 0.5 s steps, current 1.0 and
//     each older sample 0.2 dimmer (0.8, 0.6, 0.4, 0.2); static objects 1.0
//   2 road map: lanes, lane connectors and intersections 0.5; pick-up/drop-off areas
//     0.75; crosswalks and stop lines 1.0. (road 1.0 and crosswalks 0.5 were the first plan;
//     under max-combination that would erase every crosswalk lying on a lane, so the
//     values are swapped; a pick-up area lies on its lane, so it sits between them.)
//   3 baseline paths, 1 px wide: lanes and lane connectors 1.0, lane connectors whose
//     traffic light is red 0.5
//   4 route: the route's roadblocks 1.0 and its roadblock connectors, drawn per lane
//     connector, leaving out the connectors whose light is red
//   5 ego speed: a constant plane, speed / 30 m/s (clamped to 1)
// Traffic lights thus reach the network twice (dimmed baselines, the route cut at red
// connectors) and the solver through the route (see host/collision).
#include <cmath>
#include <span>
#include <vector>

#include "host/features/channels.h"
#include "host/ops/raster_op.h"
#include "host/scene/map.h"
#include "host/scene/scenario.h"
#include "host/tensor/tensor.h"
#include "kernels/raster.h"

namespace hoplan::features {

struct FeatureInput {
  const scene::Frame* current = nullptr;
  std::vector<const scene::Frame*> past;  // 0.5, 1.0, 1.5, 2.0 s ago (nearest available), may be fewer
  std::span<const scene::MapId> route_roadblock_ids;
};

// The scenario at iteration k (history reaches into the 21 samples before iteration 0).
FeatureInput feature_input(const scene::Scenario& scenario, int iteration);

inline constexpr double kHistoryStepS = 0.5;
inline constexpr int kHistorySteps = 4;

// A pose's frame and what a grid sees in it (ego frame, metres, with a margin): map
// geometry moved into the frame and cut to the view, into a scene. Every point list, the
// intermediate ones too, is one of the scene's spares (RasterScene::take_points), so a
// scene rebuilt each step allocates nothing once its spares are large enough.
struct EgoFrame {
  scene::Pose pose;
  scene::Aabb view;
  double c = std::cos(pose.heading), s = std::sin(pose.heading);
  // scene::to_local with the rotation computed once per frame.
  scene::Point local(scene::Point p) const {
    const double dx = p.x - pose.x, dy = p.y - pose.y;
    return {c * dx + s * dy, -s * dx + c * dy};
  }
  void local(std::span<const scene::Point> pts, std::vector<scene::Point>& out) const {
    out.resize(pts.size());
    for (std::size_t i = 0; i < pts.size(); ++i) out[i] = local(pts[i]);
  }
  // A polygon clipped to the view (long lanes run for hundreds of metres); dropped when
  // nothing of it is seen.
  void polygon(kernels::RasterScene& out, std::span<const scene::Point> pts, int channel, float value) const;
  // The runs of a polyline that the view sees.
  void polyline(kernels::RasterScene& out, std::span<const scene::Point> pts, double width, int channel, float value) const;
};

// Reused storage for build_raster_scene's map queries (a FeatureBuilder keeps one).
struct SceneScratch {
  std::vector<scene::MapObjectRef> refs;
};

// The primitives of channels 0-4, in the ego frame, clipped to the grid's reach. `out` is
// recycled (RasterScene::recycle), not freed, so its point lists are reused.
void build_raster_scene(const scene::Map& map, const FeatureInput& in, const kernels::GridSpec& grid, kernels::RasterScene& out,
                        SceneScratch* scratch = nullptr);

// Channel 4's primitives alone (the route's roadblocks and the lane connectors of its
// roadblock connectors whose light is not red), in the ego frame, clipped to `grid`.
void build_route_scene(const scene::Map& map, const FeatureInput& in, const kernels::GridSpec& grid, kernels::RasterScene& out);

// Channel 0: the ego's footprint at the origin of its frame (rear axle, heading 0).
void add_ego_box(kernels::RasterScene& out);

// The speed channel's value: speed / 30 m/s, clamped to 1.
float speed_value(const FeatureInput& in);
float speed_value(double speed_mps);

// Builds the raster [1, 6, rows, cols] through the raster op; buffers reused per call.
class FeatureBuilder {
 public:
  explicit FeatureBuilder(ops::ComputeDevice device, kernels::GridSpec grid = kernels::kRasterGrid,
                          kernels::Coverage coverage = kernels::Coverage::Hard)
      : op_(std::move(device)), grid_(grid), coverage_(coverage) {}
  void build(const scene::Map& map, const FeatureInput& in, Tensor& out);
  // GL only: the same raster into out, on the device (out is allocated [1, 6, rows, cols]):
  // only the primitives go up, and the speed plane is set there.
  void build_on_device(const scene::Map& map, const FeatureInput& in, gl::GpuTensor& out);
  // GL only, in two halves, so that the raster's primitives go up with other rasters': the
  // scene staged in `batch` (RasterOp::stage; its index returned), and, once the batch is
  // sent, drawn into out with the speed plane set there.
  std::size_t stage(const scene::Map& map, const FeatureInput& in, ops::RasterOp& batch);
  void draw_staged(ops::RasterOp& batch, std::size_t index, const FeatureInput& in, gl::GpuTensor& out) const;
  const kernels::RasterScene& last_scene() const { return scene_; }

 private:
  ops::RasterOp op_;
  kernels::GridSpec grid_;
  kernels::Coverage coverage_;
  kernels::RasterScene scene_;
  SceneScratch scratch_;
};

}  // namespace hoplan::features
