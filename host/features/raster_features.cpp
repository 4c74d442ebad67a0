#include "host/features/raster_features.h"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "host/scene/vehicle.h"

namespace hoplan::features {

using scene::Point;

FeatureInput feature_input(const scene::Scenario& s, int iteration) {
  FeatureInput in;
  in.current = &s.at(iteration);
  const int per_step = static_cast<int>(std::lround(kHistoryStepS / 0.1));
  for (int k = 1; k <= kHistorySteps; ++k) {
    const int back = k * per_step;
    if (iteration - back < -static_cast<int>(s.history.size())) break;
    in.past.push_back(&s.before(iteration, back));
  }
  in.route_roadblock_ids = s.route_roadblock_ids;
  return in;
}

void EgoFrame::polygon(kernels::RasterScene& out, std::span<const Point> pts, int channel, float value) const {
  std::vector<Point> moved = out.take_points(), clipped = out.take_points(), scratch = out.take_points();
  local(pts, moved);
  scene::clip_polygon_into(moved, view, clipped, scratch);
  out.give_back(std::move(moved));
  out.give_back(std::move(scratch));
  if (clipped.size() >= 3) out.polygons.push_back({std::move(clipped), channel, value});
  else out.give_back(std::move(clipped));
}

void EgoFrame::polyline(kernels::RasterScene& out, std::span<const Point> pts, double width, int channel, float value) const {
  std::vector<Point> moved = out.take_points();
  local(pts, moved);
  scene::for_each_clipped_run(moved, view, [&](std::span<const Point> run) {
    std::vector<Point> v = out.take_points();
    v.assign(run.begin(), run.end());
    out.polylines.push_back({std::move(v), width, channel, value});
  });
  out.give_back(std::move(moved));
}

namespace {

// The light of a lane connector in the frame (the last entry for it, as a map keyed by
// connector would keep), by a scan: a frame has tens of lights, and the scan allocates nothing.
bool is_red(std::span<const scene::TrafficLight> lights, scene::MapId connector) {
  for (std::size_t i = lights.size(); i-- > 0;)
    if (lights[i].lane_connector_id == connector) return lights[i].status == scene::LightStatus::Red;
  return false;
}

// Channel 4: the route's roadblocks, and its roadblock connectors drawn per lane
// connector leaving out those whose light is red.
void add_route(const scene::Map& map, const FeatureInput& in, const EgoFrame& f, const scene::Aabb& box, std::span<const scene::TrafficLight> light,
               kernels::RasterScene& out) {
  for (scene::MapId id : in.route_roadblock_ids) {
    if (const auto* rb = map.roadblock(id)) {
      if (scene::bounds(rb->polygon).intersects(box)) f.polygon(out, rb->polygon, kChannelRoute, 1.0f);
    } else if (const auto* rbc = map.roadblock_connector(id)) {
      if (!scene::bounds(rbc->polygon).intersects(box)) continue;
      bool any_polygon = false;
      for (scene::MapId cid : rbc->lane_connectors)
        if (const auto* c = map.lane_connector(cid); c && c->polygon.size() >= 3) {
          any_polygon = true;
          if (!is_red(light, cid)) f.polygon(out, c->polygon, kChannelRoute, 1.0f);
        }
      if (!any_polygon) f.polygon(out, rbc->polygon, kChannelRoute, 1.0f);
    }
  }
}

// The ego frame of a grid, and the map box it can see.
EgoFrame ego_frame(const scene::Pose& ego, const kernels::GridSpec& grid) {
  const double margin = 2.0;
  return {ego,
          {grid.center_x - 0.5 * grid.rows * grid.resolution - margin, grid.center_y - 0.5 * grid.cols * grid.resolution - margin,
           grid.center_x + 0.5 * grid.rows * grid.resolution + margin, grid.center_y + 0.5 * grid.cols * grid.resolution + margin}};
}
scene::Aabb map_box(const scene::Pose& ego, const kernels::GridSpec& grid) {
  // A square around the ego of the grid's half diagonal (plus its centre's offset).
  const double reach = 0.5 * std::hypot(grid.rows * grid.resolution, grid.cols * grid.resolution) + std::hypot(grid.center_x, grid.center_y) + 1.0;
  return {ego.x - reach, ego.y - reach, ego.x + reach, ego.y + reach};
}


}  // namespace

void build_raster_scene(const scene::Map& map, const FeatureInput& in, const kernels::GridSpec& grid, kernels::RasterScene& out,
                        SceneScratch* scratch) {
  out.recycle();
  if (!in.current) throw std::invalid_argument("features: no current frame");
  const scene::EgoState& ego = in.current->ego;
  for (double v : {ego.rear_axle.x, ego.rear_axle.y, ego.rear_axle.heading, ego.vx, ego.vy})
    if (!std::isfinite(v)) throw std::invalid_argument("features: the ego state at t=" + std::to_string(ego.timestamp_us) + " us is not finite");
  const EgoFrame f = ego_frame(ego.rear_axle, grid);
  const scene::Aabb box = map_box(ego.rear_axle, grid);
  const std::span<const scene::TrafficLight> light = in.current->lights;
  const auto& d = map.data();
  SceneScratch local_scratch;
  std::vector<scene::MapObjectRef>& refs = (scratch ? *scratch : local_scratch).refs;
  auto in_box = [&](scene::Layer layer) -> const std::vector<scene::MapObjectRef>& {
    map.objects_in_box(box, layer, refs);
    return refs;
  };

  add_ego_box(out);
  // 1: objects, history dimmer.
  auto add_objects = [&](const scene::Frame& fr, float value, bool agents_only) {
    for (const auto& o : fr.objects) {
      if (agents_only && !scene::is_agent(o.type)) continue;
      const Point c = f.local(o.center.point());
      out.boxes.push_back({c, scene::wrap_angle(o.center.heading - ego.rear_axle.heading), o.length, o.width, kChannelAgents, value});
    }
  };
  for (size_t k = in.past.size(); k-- > 0;) add_objects(*in.past[k], static_cast<float>(0.8 - 0.2 * static_cast<double>(k)), true);
  add_objects(*in.current, 1.0f, false);

  // 2: road map.
  for (const auto& r : in_box(scene::Layer::Lane)) f.polygon(out, d.lanes[static_cast<size_t>(r.index)].polygon, kChannelRoad, 0.5f);
  for (const auto& r : in_box(scene::Layer::LaneConnector))
    if (const auto& c = d.lane_connectors[static_cast<size_t>(r.index)]; c.polygon.size() >= 3)
      f.polygon(out, c.polygon, kChannelRoad, 0.5f);
  for (const auto& r : in_box(scene::Layer::Intersection))
    f.polygon(out, d.intersections[static_cast<size_t>(r.index)].polygon, kChannelRoad, 0.5f);
  for (const auto& r : in_box(scene::Layer::Pudo))
    f.polygon(out, d.pudo[static_cast<size_t>(r.index)].polygon, kChannelRoad, 0.75f);
  for (const auto& r : in_box(scene::Layer::Crosswalk))
    f.polygon(out, d.crosswalks[static_cast<size_t>(r.index)].polygon, kChannelRoad, 1.0f);
  for (const auto& r : in_box(scene::Layer::StopLine))
    f.polygon(out, d.stop_lines[static_cast<size_t>(r.index)].polygon, kChannelRoad, 1.0f);

  // 3: baselines, red connectors dimmed.
  for (const auto& r : in_box(scene::Layer::Lane))
    f.polyline(out, d.lanes[static_cast<size_t>(r.index)].baseline, grid.resolution, kChannelBaselines, 1.0f);
  for (const auto& r : in_box(scene::Layer::LaneConnector)) {
    const auto& c = d.lane_connectors[static_cast<size_t>(r.index)];
    f.polyline(out, c.baseline, grid.resolution, kChannelBaselines, is_red(light, c.id) ? 0.5f : 1.0f);
  }

  // 4: route, cut at red connectors.
  add_route(map, in, f, box, light, out);

  // 5: the speed plane is a constant, filled after rasterization (see speed_value).
}

void build_route_scene(const scene::Map& map, const FeatureInput& in, const kernels::GridSpec& grid, kernels::RasterScene& out) {
  out.recycle();
  if (!in.current) throw std::invalid_argument("features: no current frame");
  const scene::Pose& ego = in.current->ego.rear_axle;
  add_route(map, in, ego_frame(ego, grid), map_box(ego, grid), in.current->lights, out);
}

void add_ego_box(kernels::RasterScene& out) {
  out.boxes.push_back({{scene::kPacifica.center_offset(), 0.0}, 0.0, scene::kPacifica.length(), scene::kPacifica.width,
                       kChannelEgo, 1.0f});
}

float speed_value(double speed_mps) { return static_cast<float>(std::min(speed_mps / kSpeedNormaliser, 1.0)); }
float speed_value(const FeatureInput& in) { return speed_value(in.current->ego.speed()); }

void FeatureBuilder::build(const scene::Map& map, const FeatureInput& in, Tensor& out) {
  build_raster_scene(map, in, grid_, scene_, &scratch_);
  op_.run(scene_, grid_, kRasterChannels, coverage_, out);
  // Channel 5: a constant plane needs no coverage test.
  const float v = speed_value(in);
  const size_t plane = static_cast<size_t>(grid_.rows) * static_cast<size_t>(grid_.cols);
  std::fill_n(out.data() + kChannelSpeed * plane, plane, v);
}

void FeatureBuilder::build_on_device(const scene::Map& map, const FeatureInput& in, gl::GpuTensor& out) {
  build_raster_scene(map, in, grid_, scene_, &scratch_);
  out.allocate({1, kRasterChannels, grid_.rows, grid_.cols}, gl::DType::F32);
  op_.run_on_device(scene_, grid_, kRasterChannels, coverage_, out.buffer);
  const std::size_t plane = static_cast<std::size_t>(grid_.rows) * static_cast<std::size_t>(grid_.cols) * sizeof(float);
  out.buffer.fill_float(speed_value(in), kChannelSpeed * plane, plane);
}

std::size_t FeatureBuilder::stage(const scene::Map& map, const FeatureInput& in, ops::RasterOp& batch) {
  build_raster_scene(map, in, grid_, scene_, &scratch_);
  return batch.stage(scene_, grid_, kRasterChannels, coverage_);
}

void FeatureBuilder::draw_staged(ops::RasterOp& batch, std::size_t index, const FeatureInput& in, gl::GpuTensor& out) const {
  out.allocate({1, kRasterChannels, grid_.rows, grid_.cols}, gl::DType::F32);
  batch.draw_staged(index, out.buffer);
  const std::size_t plane = static_cast<std::size_t>(grid_.rows) * static_cast<std::size_t>(grid_.cols) * sizeof(float);
  out.buffer.fill_float(speed_value(in), kChannelSpeed * plane, plane);
}

}  // namespace hoplan::features
