#include "host/scene/map.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace hoplan::scene {

namespace {
template <class T>
void index_ids(const std::vector<T>& v, std::unordered_map<MapId, int>& out, const char* what) {
  for (size_t i = 0; i < v.size(); ++i)
    if (!out.emplace(v[i].id, static_cast<int>(i)).second)
      throw std::invalid_argument(std::string("map: duplicate ") + what + " id " + std::to_string(v[i].id));
}
}  // namespace

Map::Map(MapData data) : data_(std::move(data)) {
  index_ids(data_.lanes, lane_by_id_, "lane");
  index_ids(data_.lane_connectors, connector_by_id_, "lane connector");
  index_ids(data_.roadblocks, roadblock_by_id_, "roadblock");
  index_ids(data_.roadblock_connectors, rbc_by_id_, "roadblock connector");
  index_ids(data_.stop_lines, stop_by_id_, "stop line");

  // The lane graph from the connectors' ends.
  for (Lane& l : data_.lanes) l.incoming.clear(), l.outgoing.clear();
  for (const LaneConnector& c : data_.lane_connectors) {
    if (auto it = lane_by_id_.find(c.from_lane); it != lane_by_id_.end())
      data_.lanes[static_cast<size_t>(it->second)].outgoing.push_back(c.id);
    if (auto it = lane_by_id_.find(c.to_lane); it != lane_by_id_.end())
      data_.lanes[static_cast<size_t>(it->second)].incoming.push_back(c.id);
  }
  for (auto* layer : {&data_.road_segments, &data_.intersections, &data_.generic_drivable, &data_.carparks})
    for (const Area& a : *layer) drivable_.push_back(&a.polygon);

  // Extent and grid.
  auto grow = [&](std::span<const Point> pts) { for (const Point& p : pts) extent_.add(p); };
  for (const Lane& l : data_.lanes) grow(l.polygon), grow(l.baseline);
  for (const LaneConnector& c : data_.lane_connectors) grow(c.polygon), grow(c.baseline);
  for (const Polygon* p : drivable_) grow(*p);
  if (extent_.empty()) extent_ = Aabb{0, 0, 1, 1};
  if (!std::isfinite(extent_.x0) || !std::isfinite(extent_.y0) || !std::isfinite(extent_.x1) || !std::isfinite(extent_.y1))
    throw std::invalid_argument("map: a lane, connector or drivable area has a non-finite coordinate");
  extent_.x0 -= 1, extent_.y0 -= 1, extent_.x1 += 1, extent_.y1 += 1;
  nx_ = std::max(1, static_cast<int>(std::ceil((extent_.x1 - extent_.x0) / cell_)));
  ny_ = std::max(1, static_cast<int>(std::ceil((extent_.y1 - extent_.y0) / cell_)));
  if (static_cast<long long>(nx_) * ny_ > 4'000'000) {  // very large maps: coarser cells
    cell_ *= std::sqrt(static_cast<double>(nx_) * ny_ / 4e6);
    nx_ = std::max(1, static_cast<int>(std::ceil((extent_.x1 - extent_.x0) / cell_)));
    ny_ = std::max(1, static_cast<int>(std::ceil((extent_.y1 - extent_.y0) / cell_)));
  }
  cells_.assign(static_cast<size_t>(nx_) * static_cast<size_t>(ny_), {});

  auto add_areas = [&](const std::vector<Area>& v, Layer layer) {
    for (size_t i = 0; i < v.size(); ++i) index(layer, static_cast<int>(i), bounds(v[i].polygon));
  };
  for (size_t i = 0; i < data_.lanes.size(); ++i) {
    Aabb b = bounds(data_.lanes[i].polygon);
    for (const Point& p : data_.lanes[i].baseline) b.add(p);
    index(Layer::Lane, static_cast<int>(i), b);
  }
  for (size_t i = 0; i < data_.lane_connectors.size(); ++i) {
    Aabb b = bounds(data_.lane_connectors[i].polygon);
    for (const Point& p : data_.lane_connectors[i].baseline) b.add(p);
    index(Layer::LaneConnector, static_cast<int>(i), b);
  }
  for (size_t i = 0; i < data_.roadblocks.size(); ++i)
    index(Layer::Roadblock, static_cast<int>(i), bounds(data_.roadblocks[i].polygon));
  for (size_t i = 0; i < data_.roadblock_connectors.size(); ++i)
    index(Layer::RoadblockConnector, static_cast<int>(i), bounds(data_.roadblock_connectors[i].polygon));
  for (size_t i = 0; i < data_.stop_lines.size(); ++i)
    index(Layer::StopLine, static_cast<int>(i), bounds(data_.stop_lines[i].polygon));
  add_areas(data_.intersections, Layer::Intersection);
  add_areas(data_.crosswalks, Layer::Crosswalk);
  add_areas(data_.walkways, Layer::Walkway);
  add_areas(data_.carparks, Layer::Carpark);
  add_areas(data_.pudo, Layer::Pudo);
  for (size_t i = 0; i < drivable_.size(); ++i) index(Layer::DrivableArea, static_cast<int>(i), bounds(*drivable_[i]));
}

void Map::index(Layer layer, int i, const Aabb& box) {
  if (box.empty()) return;
  const int e = static_cast<int>(entries_.size());
  entries_.push_back({{layer, i}, box});
  long long covered = 0;
  visit_cell_range(box, [&](int cx0, int cx1, int cy0, int cy1) {
    covered = static_cast<long long>(cx1 - cx0 + 1) * static_cast<long long>(cy1 - cy0 + 1);
  });
  if (covered > kMaxCellsPerObject) {
    wide_.push_back(e);
    return;
  }
  visit_cells(box, [&](size_t cell) { cells_[cell].push_back(e); });
}

std::size_t Map::indexed_cell_entries() const {
  std::size_t n = 0;
  for (const auto& c : cells_) n += c.size();
  return n;
}

template <class F>
void Map::visit_cell_range(const Aabb& q, F&& f) const {
  if (q.x1 < extent_.x0 || q.y1 < extent_.y0 || q.x0 > extent_.x1 || q.y0 > extent_.y1) return;
  const int cx0 = std::clamp(static_cast<int>(std::floor((q.x0 - extent_.x0) / cell_)), 0, nx_ - 1);
  const int cx1 = std::clamp(static_cast<int>(std::floor((q.x1 - extent_.x0) / cell_)), 0, nx_ - 1);
  const int cy0 = std::clamp(static_cast<int>(std::floor((q.y0 - extent_.y0) / cell_)), 0, ny_ - 1);
  const int cy1 = std::clamp(static_cast<int>(std::floor((q.y1 - extent_.y0) / cell_)), 0, ny_ - 1);
  f(cx0, cx1, cy0, cy1);
}

template <class F>
void Map::visit_cells(const Aabb& q, F&& f) const {
  visit_cell_range(q, [&](int cx0, int cx1, int cy0, int cy1) {
    for (int cy = cy0; cy <= cy1; ++cy)
      for (int cx = cx0; cx <= cx1; ++cx) f(static_cast<size_t>(cy) * static_cast<size_t>(nx_) + static_cast<size_t>(cx));
  });
}

const Polygon& Map::polygon_of(MapObjectRef r) const {
  const auto i = static_cast<size_t>(r.index);
  switch (r.layer) {
    case Layer::Lane: return data_.lanes[i].polygon;
    case Layer::LaneConnector: return data_.lane_connectors[i].polygon;
    case Layer::Roadblock: return data_.roadblocks[i].polygon;
    case Layer::RoadblockConnector: return data_.roadblock_connectors[i].polygon;
    case Layer::StopLine: return data_.stop_lines[i].polygon;
    case Layer::Intersection: return data_.intersections[i].polygon;
    case Layer::Crosswalk: return data_.crosswalks[i].polygon;
    case Layer::Walkway: return data_.walkways[i].polygon;
    case Layer::Carpark: return data_.carparks[i].polygon;
    case Layer::Pudo: return data_.pudo[i].polygon;
    case Layer::DrivableArea: return *drivable_[i];
  }
  throw std::logic_error("map: unknown layer");
}

MapId Map::id_of(MapObjectRef r) const {
  const auto i = static_cast<size_t>(r.index);
  switch (r.layer) {
    case Layer::Lane: return data_.lanes[i].id;
    case Layer::LaneConnector: return data_.lane_connectors[i].id;
    case Layer::Roadblock: return data_.roadblocks[i].id;
    case Layer::RoadblockConnector: return data_.roadblock_connectors[i].id;
    case Layer::StopLine: return data_.stop_lines[i].id;
    case Layer::Intersection: return data_.intersections[i].id;
    case Layer::Crosswalk: return data_.crosswalks[i].id;
    case Layer::Walkway: return data_.walkways[i].id;
    case Layer::Carpark: return data_.carparks[i].id;
    case Layer::Pudo: return data_.pudo[i].id;
    case Layer::DrivableArea: return r.index;
  }
  throw std::logic_error("map: unknown layer");
}

std::vector<MapObjectRef> Map::objects_near(Point p, double radius, Layer layer) const {
  std::vector<MapObjectRef> out;
  objects_near(p, radius, layer, out);
  return out;
}

void Map::objects_near(Point p, double radius, Layer layer, std::vector<MapObjectRef>& out) const {
  // Candidates by bounding box, each once and by index; then the exact distance keeps
  // those within reach, in the same order.
  objects_in_box({p.x - radius, p.y - radius, p.x + radius, p.y + radius}, layer, out);
  std::erase_if(out, [&](const MapObjectRef& ref) {
    const auto i = static_cast<size_t>(ref.index);
    double d = distance_to_polygon(polygon_of(ref), p);
    if (layer == Layer::Lane) d = std::min(d, distance_to_polyline(data_.lanes[i].baseline, p));
    if (layer == Layer::LaneConnector) d = std::min(d, distance_to_polyline(data_.lane_connectors[i].baseline, p));
    return !(d <= radius);
  });
}

std::vector<MapObjectRef> Map::objects_in_box(const Aabb& box, Layer layer) const {
  std::vector<MapObjectRef> out;
  objects_in_box(box, layer, out);
  return out;
}

void Map::objects_in_box(const Aabb& box, Layer layer, std::vector<MapObjectRef>& out) const {
  out.clear();
  visit_cells(box, [&](size_t cell) {
    for (int e : cells_[cell]) {
      const Entry& en = entries_[static_cast<size_t>(e)];
      if (en.ref.layer == layer && en.box.intersects(box)) out.push_back(en.ref);
    }
  });
  for (int e : wide_) {
    const Entry& en = entries_[static_cast<size_t>(e)];
    if (en.ref.layer == layer && en.box.intersects(box)) out.push_back(en.ref);
  }
  // An object spanning several cells is met once per cell.
  std::sort(out.begin(), out.end(), [](const MapObjectRef& a, const MapObjectRef& b) { return a.index < b.index; });
  out.erase(std::unique(out.begin(), out.end(), [](const MapObjectRef& a, const MapObjectRef& b) { return a.index == b.index; }), out.end());
}

std::vector<MapObjectRef> Map::objects_at(Point p, Layer layer) const {
  std::vector<MapObjectRef> out;
  const Aabb q{p.x, p.y, p.x, p.y};
  auto offer = [&](int e) {
    const Entry& en = entries_[static_cast<size_t>(e)];
    if (en.ref.layer != layer || en.box.distance_to(p) > 0.0) return;
    const Polygon& poly = polygon_of(en.ref);
    if (poly.size() >= 3 && contains(poly, p)) out.push_back(en.ref);
  };
  visit_cells(q, [&](size_t cell) {
    for (int e : cells_[cell]) offer(e);
  });
  for (int e : wide_) offer(e);
  return out;  // a point lies in exactly one cell, and a wide object is in none: no duplicates
}

const Lane* Map::lane_at(Point p) const {
  const auto refs = objects_at(p, Layer::Lane);
  const Lane* best = nullptr;
  for (const MapObjectRef& r : refs) {
    const Lane* l = &data_.lanes[static_cast<size_t>(r.index)];
    if (!best || l->id < best->id) best = l;
  }
  return best;
}

std::optional<Map::NearestLane> Map::nearest_lane(Point p, double max_distance) const {
  std::optional<NearestLane> best;
  for (double r = std::min(5.0, max_distance);; r = std::min(r * 3.0, max_distance)) {
    for (Layer layer : {Layer::Lane, Layer::LaneConnector})
      for (const MapObjectRef& ref : objects_near(p, r, layer)) {
        const bool conn = layer == Layer::LaneConnector;
        const auto i = static_cast<size_t>(ref.index);
        const Polyline& line = conn ? data_.lane_connectors[i].baseline : data_.lanes[i].baseline;
        const double d = distance_to_polyline(line, p);
        const MapId id = conn ? data_.lane_connectors[i].id : data_.lanes[i].id;
        if (d <= r && (!best || d < best->distance || (d == best->distance && id < best->id))) best = NearestLane{id, conn, d};
      }
    if (best || r >= max_distance) return best;
  }
}

double Map::distance_to_drivable_area(Point p, double max_distance) const {
  if (in_drivable_area(p)) return 0.0;
  double best = max_distance;
  for (const MapObjectRef& r : objects_near(p, max_distance, Layer::DrivableArea))
    best = std::min(best, distance_to_polygon(polygon_of(r), p));
  return best;
}

template <class T>
static const T* find_in(const std::vector<T>& v, const std::unordered_map<MapId, int>& idx, MapId id) {
  const auto it = idx.find(id);
  return it == idx.end() ? nullptr : &v[static_cast<size_t>(it->second)];
}
const Lane* Map::lane(MapId id) const { return find_in(data_.lanes, lane_by_id_, id); }
const LaneConnector* Map::lane_connector(MapId id) const { return find_in(data_.lane_connectors, connector_by_id_, id); }
const Roadblock* Map::roadblock(MapId id) const { return find_in(data_.roadblocks, roadblock_by_id_, id); }
const RoadblockConnector* Map::roadblock_connector(MapId id) const { return find_in(data_.roadblock_connectors, rbc_by_id_, id); }
const StopLine* Map::stop_line(MapId id) const { return find_in(data_.stop_lines, stop_by_id_, id); }
const Polyline* Map::baseline(MapId id) const {
  if (const Lane* l = lane(id)) return &l->baseline;
  if (const LaneConnector* c = lane_connector(id)) return &c->baseline;
  return nullptr;
}

}  // namespace hoplan::scene
