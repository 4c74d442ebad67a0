#pragma once
// The map half of the scene model: nuPlan's vector layers as typed data, in the map's
// UTM frame (metres), and the queries the planner, simulator and metrics run every
// 0.1 s step, through a uniform-grid spatial index.
#include <cstdint>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "host/scene/geometry.h"

namespace hoplan::scene {

using MapId = std::int64_t;

// nuPlan's stop_polygon_type_fid.
enum class StopLineType : int { PedCrossing = 0, StopSign = 1, TrafficLight = 2, TurnStop = 3 };

struct Lane {
  MapId id = 0;
  MapId roadblock_id = 0;  // lane_group_fid
  int lane_index = 0;      // smaller lies further left
  Polygon polygon;
  Polyline baseline;  // centreline in the direction of travel
  Polyline left_boundary, right_boundary;
  std::optional<double> speed_limit;  // m/s; NaN/None in the file -> empty
  std::vector<MapId> incoming;        // lane connectors entering this lane
  std::vector<MapId> outgoing;        // lane connectors leaving it
};

struct LaneConnector {
  MapId id = 0;
  MapId roadblock_connector_id = 0;
  MapId from_lane = 0;  // column exit_lane_fid: the lane it leaves
  MapId to_lane = 0;    // column entry_lane_fid: the lane it enters
  std::optional<MapId> intersection_id;
  std::optional<double> speed_limit;
  Polyline baseline;
  Polygon polygon;  // gen_lane_connectors_scaled_width_polygons
  Polyline left_boundary, right_boundary;
  std::vector<MapId> stop_lines;  // traffic_light_stop_line_fids
  bool has_traffic_light() const { return !stop_lines.empty(); }
};

struct Roadblock {  // lane group
  MapId id = 0;
  Polygon polygon;
  std::vector<MapId> lanes;  // by lane_index, left to right
};

struct RoadblockConnector {  // lane-group connector
  MapId id = 0;
  Polygon polygon;
  MapId from_roadblock = 0, to_roadblock = 0;
  std::optional<MapId> intersection_id;
  std::vector<MapId> lane_connectors;
};

struct Area {  // intersections, crosswalks, walkways, car parks, road segments, ...
  MapId id = 0;
  Polygon polygon;
};

struct StopLine {
  MapId id = 0;
  Polygon polygon;
  StopLineType type = StopLineType::StopSign;
};

struct Boundary {
  MapId id = 0;
  Polyline line;
};

struct TrafficLightPoint {
  MapId id = 0;
  Point position;
};

// Everything a map file holds, by layer. IDs are the layers' fids.
struct MapData {
  std::string location;  // e.g. us-nv-las-vegas-strip (nuPlan's map name)
  std::string version;   // e.g. 9.15.1915
  int utm_epsg = 32611;  // the projected CRS of the `meta` layer
  std::vector<Lane> lanes;
  std::vector<LaneConnector> lane_connectors;
  std::vector<Roadblock> roadblocks;
  std::vector<RoadblockConnector> roadblock_connectors;
  std::vector<Area> intersections, crosswalks, walkways, carparks, road_segments, generic_drivable, pudo;
  std::vector<StopLine> stop_lines;
  std::vector<Boundary> boundaries;
  std::vector<TrafficLightPoint> traffic_lights;
};

// nuPlan's SemanticMapLayer values for the layers hoplan indexes.
enum class Layer : int {
  Lane = 0,
  Intersection = 1,
  StopLine = 2,
  Crosswalk = 4,
  DrivableArea = 5,
  LaneConnector = 11,
  Walkway = 14,
  Carpark = 15,
  Pudo = 16,
  Roadblock = 17,
  RoadblockConnector = 18,
};

struct MapObjectRef {
  Layer layer;
  int index;  // into the layer's vector in MapData (for DrivableArea: see Map::drivable_polygon)
};

// A built map: the data, id lookups, the lane graph and the spatial index.
// Immutable after construction, so one instance is shared read-only across threads.
class Map {
 public:
  explicit Map(MapData data);

  const MapData& data() const { return data_; }
  const Lane* lane(MapId id) const;
  const LaneConnector* lane_connector(MapId id) const;
  const Roadblock* roadblock(MapId id) const;
  const RoadblockConnector* roadblock_connector(MapId id) const;
  const StopLine* stop_line(MapId id) const;
  // The baseline of a lane or a lane connector ("lane-like" objects share ids space).
  const Polyline* baseline(MapId lane_or_connector) const;

  // Objects of `layer` whose polygon (or line) lies within `radius` of p.
  std::vector<MapObjectRef> objects_near(Point p, double radius, Layer layer) const;
  // The same into `out` (cleared first; its storage kept, for a query made every step).
  void objects_near(Point p, double radius, Layer layer, std::vector<MapObjectRef>& out) const;
  // Objects of `layer` whose bounding box meets `box` (no exact test: the cheap query
  // feature building uses before clipping to its grid).
  std::vector<MapObjectRef> objects_in_box(const Aabb& box, Layer layer) const;
  // The same into `out` (cleared first; its storage kept, for a query made every step).
  void objects_in_box(const Aabb& box, Layer layer, std::vector<MapObjectRef>& out) const;
  // Polygons of `layer` containing p.
  std::vector<MapObjectRef> objects_at(Point p, Layer layer) const;
  bool in_layer(Point p, Layer layer) const { return !objects_at(p, layer).empty(); }
  // The lane whose polygon contains p (first by id), or null.
  const Lane* lane_at(Point p) const;
  // The lane or lane connector whose baseline is nearest to p, within max_distance.
  struct NearestLane {
    MapId id = 0;
    bool is_connector = false;
    double distance = 0.0;
  };
  std::optional<NearestLane> nearest_lane(Point p, double max_distance = 50.0) const;
  bool in_drivable_area(Point p) const { return in_layer(p, Layer::DrivableArea); }
  // 0 inside the drivable area, else the distance to it (capped at max_distance).
  double distance_to_drivable_area(Point p, double max_distance = 50.0) const;
  // The polygons DRIVABLE_AREA is the union of: road segments, intersections, generic
  // drivable areas, car parks.
  const Polygon& drivable_polygon(int index) const { return *drivable_[static_cast<size_t>(index)]; }
  int drivable_polygon_count() const { return static_cast<int>(drivable_.size()); }
  const Polygon& polygon_of(MapObjectRef ref) const;
  MapId id_of(MapObjectRef ref) const;
  // The spatial index's size: entries listed in grid cells (summed over cells), and
  // objects too wide for cells (checked by every query instead).
  std::size_t indexed_cell_entries() const;
  std::size_t wide_objects() const { return wide_.size(); }
  // An object whose box covers more cells than this is kept in the wide list: a map with a
  // few far-flung coordinates would otherwise list each of them in millions of cells.
  static constexpr long long kMaxCellsPerObject = 65'536;

 private:
  struct Entry {
    MapObjectRef ref;
    Aabb box;
  };
  void index(Layer layer, int i, const Aabb& box);
  template <class F>
  void visit_cells(const Aabb& query, F&& f) const;
  template <class F>
  void visit_cell_range(const Aabb& query, F&& f) const;  // f(cx0, cx1, cy0, cy1), not called when outside

  MapData data_;
  std::unordered_map<MapId, int> lane_by_id_, connector_by_id_, roadblock_by_id_, rbc_by_id_, stop_by_id_;
  std::vector<const Polygon*> drivable_;
  // Uniform grid over the map's bounds: cell -> entries overlapping it.
  double cell_ = 25.0;
  Aabb extent_;
  int nx_ = 1, ny_ = 1;
  std::vector<Entry> entries_;
  std::vector<std::vector<int>> cells_;
  std::vector<int> wide_;  // entries covering more than kMaxCellsPerObject cells
};

}  // namespace hoplan::scene
