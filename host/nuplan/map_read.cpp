// Reading nuPlan maps: the version file, then map.gpkg's layers into the scene model,
// reprojected to the map's UTM zone.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>

#include "host/nuplan/gpkg_geometry.h"
#include "host/nuplan/map_io.h"
#include "host/nuplan/sqlite.h"

namespace hoplan::nuplan {

using gpkg::Geometry;
using scene::MapData;
using scene::MapId;
using scene::Point;

std::string map_version(const std::string& root, const std::string& location) {
  const std::string path = root + "/nuplan-maps-v1.0.json";
  std::ifstream in(path);
  if (!in) throw DataError(path + ": no such file (the maps root must hold nuPlan's version file)");
  nlohmann::json j;
  try {
    in >> j;
  } catch (const std::exception& e) {
    throw DataError(path + ": not valid JSON: " + e.what());
  }
  if (!j.contains(location)) throw DataError(path + ": no entry for map location '" + location + "'");
  if (!j[location].contains("version") || !j[location]["version"].is_string())
    throw DataError(path + ": location '" + location + "' has no \"version\"");
  return j[location]["version"].get<std::string>();
}

std::string map_path(const std::string& root, const std::string& location) {
  return root + "/" + location + "/" + map_version(root, location) + "/map.gpkg";
}

namespace {

std::string drop_closing(std::vector<Point>& ring) {
  if (ring.size() > 1 && ring.front().x == ring.back().x && ring.front().y == ring.back().y) ring.pop_back();
  return {};
}

struct LayerReader {
  const Database& db;
  const UtmTransform* transform;  // null when the layer is already projected

  // Reads `columns` (after fid, geom) of every row of `table`, ordered by fid.
  template <class F>
  void each(const std::string& table, const std::vector<std::string>& columns, F&& f, bool optional = false) const {
    if (!db.has_table(table)) {
      if (optional) return;
      throw DataError(db.path() + ": missing layer '" + table + "'");
    }
    std::vector<std::string> all{"fid", "geom"};
    all.insert(all.end(), columns.begin(), columns.end());
    db.require_columns(table, all);
    std::string sql = "SELECT fid, geom";
    for (const auto& c : columns) sql += ", " + c;
    sql += " FROM " + table + " ORDER BY fid";
    Statement s = db.prepare(sql);
    while (s.step()) {
      const MapId fid = s.int64(0);
      const std::string where = db.path() + ": layer '" + table + "' fid " + std::to_string(fid);
      Geometry g = s.is_null(1) ? Geometry{} : gpkg::parse_blob(s.blob(1), where);
      for (auto& r : g.rings) {
        for (const Point& p : r)
          if (!std::isfinite(p.x) || !std::isfinite(p.y)) throw DataError(where + ": non-finite coordinate");
        if (transform && !r.empty()) {
          std::vector<double> xs(r.size()), ys(r.size());
          for (size_t i = 0; i < r.size(); ++i) xs[i] = r[i].x, ys[i] = r[i].y;
          transform->to_utm(xs.data(), ys.data(), r.size());
          for (size_t i = 0; i < r.size(); ++i) {
            // PROJ gives inf for a latitude or longitude it cannot project (found by fuzz_map_gpkg).
            if (!std::isfinite(xs[i]) || !std::isfinite(ys[i]))
              throw DataError(where + ": coordinate (" + std::to_string(r[i].x) + ", " + std::to_string(r[i].y) +
                              ") does not project to the map's UTM zone");
            r[i] = {xs[i], ys[i]};
          }
        }
      }
      f(fid, g, s, where);
    }
  }
};

int parse_epsg(const std::string& s, const std::string& where) {
  const auto pos = s.find(':');
  try {
    return std::stoi(pos == std::string::npos ? s : s.substr(pos + 1));
  } catch (...) {
    throw DataError(where + ": cannot read an EPSG code from '" + s + "'");
  }
}

std::vector<MapId> parse_id_list(const std::string& s) {
  std::vector<MapId> out;
  std::string tok;
  for (char c : s + ",") {
    if (c == ',' || c == ' ' || c == ';' || c == '[' || c == ']') {
      if (!tok.empty()) out.push_back(std::stoll(tok)), tok.clear();
    } else {
      tok += c;
    }
  }
  return out;
}

}  // namespace

scene::MapData read_map_gpkg(const std::string& path) {
  // SQLite opens an empty file as an empty database; say what it is instead of a missing layer.
  if (std::error_code ec; std::filesystem::is_regular_file(path, ec) && std::filesystem::file_size(path, ec) == 0)
    throw DataError(path + ": an empty file (0 bytes), not a GeoPackage");
  Database db(path, Database::Mode::ReadOnly);
  if (!db.has_table("meta") && !db.has_table("gpkg_contents"))
    throw DataError(path + ": not a GeoPackage (no table 'gpkg_contents' or 'meta')");
  MapData m;
  std::map<std::string, std::string> meta;
  if (db.has_table("meta")) {
    db.require_columns("meta", {"key", "value"});
    Statement s = db.prepare("SELECT key, value FROM meta");
    while (s.step()) meta[s.text(0)] = s.text(1);
  }
  if (!meta.count("projectedCoordSystem"))
    throw DataError(path + ": layer 'meta' has no 'projectedCoordSystem' (the UTM CRS to reproject to)");
  m.utm_epsg = parse_epsg(meta["projectedCoordSystem"], path + ": meta.projectedCoordSystem");
  m.location = meta.count("location") ? meta["location"] : std::filesystem::path(path).parent_path().parent_path().filename().string();
  m.version = meta.count("version") ? meta["version"] : std::filesystem::path(path).parent_path().filename().string();

  // Each layer's CRS from gpkg_geometry_columns: geographic layers are reprojected.
  std::map<std::string, int> srs;
  if (db.has_table("gpkg_geometry_columns")) {
    Statement s = db.prepare("SELECT table_name, srs_id FROM gpkg_geometry_columns");
    while (s.step()) srs[s.text(0)] = static_cast<int>(s.int64(1));
  }
  const UtmTransform utm(m.utm_epsg);
  auto reader_for = [&](const std::string& table) {
    const auto it = srs.find(table);
    const bool projected = it != srs.end() && it->second == m.utm_epsg;
    return LayerReader{db, projected ? nullptr : &utm};
  };
  auto polygon_of = [&](Geometry& g, const std::string& where) {
    if (g.rings.empty() || g.rings[0].size() < 3) throw DataError(where + ": polygon has fewer than 3 points");
    drop_closing(g.rings[0]);
    return g.rings[0];
  };
  auto line_of = [&](Geometry& g, const std::string& where) {
    if (g.rings.empty() || g.rings[0].size() < 2) throw DataError(where + ": line has fewer than 2 points");
    return g.rings[0];
  };

  std::map<MapId, scene::Polyline> boundaries;
  reader_for("boundaries").each("boundaries", {}, [&](MapId fid, Geometry& g, Statement&, const std::string& w) {
    boundaries[fid] = line_of(g, w);
    m.boundaries.push_back({fid, boundaries[fid]});
  });
  std::map<MapId, scene::Polyline> lane_baselines, connector_baselines;
  reader_for("baseline_paths").each("baseline_paths", {"lane_fid", "lane_connector_fid"},
                                    [&](MapId, Geometry& g, Statement& s, const std::string& w) {
                                      if (!s.is_null(3)) connector_baselines[s.int64(3)] = line_of(g, w);
                                      else if (!s.is_null(2)) lane_baselines[s.int64(2)] = line_of(g, w);
                                    });
  auto boundary = [&](std::optional<std::int64_t> fid) {
    if (!fid) return scene::Polyline{};
    const auto it = boundaries.find(*fid);
    return it == boundaries.end() ? scene::Polyline{} : it->second;
  };

  reader_for("lanes_polygons")
      .each("lanes_polygons", {"lane_fid", "lane_group_fid", "lane_index", "left_boundary_fid", "right_boundary_fid", "speed_limit_mps"},
            [&](MapId fid, Geometry& g, Statement& s, const std::string& w) {
              scene::Lane l;
              l.id = s.is_null(2) ? fid : s.int64(2);
              l.roadblock_id = s.int64(3);
              l.lane_index = static_cast<int>(s.int64(4));
              l.polygon = polygon_of(g, w);
              l.left_boundary = boundary(s.optional_int64(5));
              l.right_boundary = boundary(s.optional_int64(6));
              l.speed_limit = s.optional_real(7);
              const auto it = lane_baselines.find(l.id);
              if (it == lane_baselines.end()) throw DataError(w + ": lane " + std::to_string(l.id) + " has no baseline path");
              l.baseline = it->second;
              m.lanes.push_back(std::move(l));
            });

  std::map<MapId, std::tuple<scene::Polygon, std::optional<std::int64_t>, std::optional<std::int64_t>>> conn_polys;
  reader_for("gen_lane_connectors_scaled_width_polygons")
      .each("gen_lane_connectors_scaled_width_polygons", {"lane_connector_fid", "left_boundary_fid", "right_boundary_fid"},
            [&](MapId, Geometry& g, Statement& s, const std::string& w) {
              conn_polys[s.int64(2)] = {polygon_of(g, w), s.optional_int64(3), s.optional_int64(4)};
            });
  reader_for("lane_connectors")
      .each("lane_connectors",
            {"exit_lane_fid", "entry_lane_fid", "lane_group_connector_fid", "intersection_fid", "speed_limit_mps",
             "traffic_light_stop_line_fids"},
            [&](MapId fid, Geometry& g, Statement& s, const std::string& w) {
              scene::LaneConnector c;
              c.id = fid;
              c.from_lane = s.int64(2);
              c.to_lane = s.int64(3);
              c.roadblock_connector_id = s.int64(4);
              c.intersection_id = s.optional_int64(5);
              c.speed_limit = s.optional_real(6);
              try {
                c.stop_lines = s.is_null(7) ? std::vector<MapId>{} : parse_id_list(s.text(7));
              } catch (...) {
                throw DataError(w + ": column 'traffic_light_stop_line_fids' is not a list of ids: '" + s.text(7) + "'");
              }
              const auto b = connector_baselines.find(fid);
              c.baseline = b != connector_baselines.end() ? b->second : line_of(g, w);
              if (const auto p = conn_polys.find(fid); p != conn_polys.end()) {
                c.polygon = std::get<0>(p->second);
                c.left_boundary = boundary(std::get<1>(p->second));
                c.right_boundary = boundary(std::get<2>(p->second));
              }
              m.lane_connectors.push_back(std::move(c));
            });

  reader_for("lane_groups_polygons").each("lane_groups_polygons", {}, [&](MapId fid, Geometry& g, Statement&, const std::string& w) {
    m.roadblocks.push_back({fid, polygon_of(g, w), {}});
  });
  reader_for("lane_group_connectors")
      .each("lane_group_connectors", {"from_lane_group_fid", "to_lane_group_fid", "intersection_fid"},
            [&](MapId fid, Geometry& g, Statement& s, const std::string& w) {
              scene::RoadblockConnector r;
              r.id = fid;
              r.polygon = polygon_of(g, w);
              r.from_roadblock = s.int64(2);
              r.to_roadblock = s.int64(3);
              r.intersection_id = s.optional_int64(4);
              m.roadblock_connectors.push_back(std::move(r));
            });
  // Roadblock membership, ordered left to right.
  {
    std::map<MapId, std::vector<std::pair<int, MapId>>> members;
    for (const auto& l : m.lanes) members[l.roadblock_id].push_back({l.lane_index, l.id});
    for (auto& rb : m.roadblocks) {
      auto& v = members[rb.id];
      std::sort(v.begin(), v.end());
      for (auto& [idx, id] : v) rb.lanes.push_back(id);
    }
    std::map<MapId, std::vector<MapId>> rbc;
    for (const auto& c : m.lane_connectors) rbc[c.roadblock_connector_id].push_back(c.id);
    for (auto& r : m.roadblock_connectors) r.lane_connectors = rbc[r.id];
  }

  auto areas = [&](const std::string& table, std::vector<scene::Area>& out, bool optional) {
    reader_for(table).each(
        table, {}, [&](MapId fid, Geometry& g, Statement&, const std::string& w) { out.push_back({fid, polygon_of(g, w)}); },
        optional);
  };
  areas("intersections", m.intersections, false);
  areas("crosswalks", m.crosswalks, false);
  areas("walkways", m.walkways, false);
  areas("carpark_areas", m.carparks, false);
  areas("road_segments", m.road_segments, false);
  areas("generic_drivable_areas", m.generic_drivable, false);
  areas("pudo", m.pudo, true);  // not in every nuPlan map
  reader_for("stop_polygons").each("stop_polygons", {"stop_polygon_type_fid"}, [&](MapId fid, Geometry& g, Statement& s, const std::string& w) {
    const auto t = s.int64(2);
    if (t < 0 || t > 3) throw DataError(w + ": column 'stop_polygon_type_fid' is " + std::to_string(t) + ", expected 0..3");
    m.stop_lines.push_back({fid, polygon_of(g, w), static_cast<scene::StopLineType>(t)});
  });
  reader_for("traffic_lights").each(
      "traffic_lights", {},
      [&](MapId fid, Geometry& g, Statement&, const std::string&) {
        if (!g.rings.empty() && !g.rings[0].empty()) m.traffic_lights.push_back({fid, g.rings[0][0]});
      },
      true);
  return m;
}

scene::MapData read_map(const std::string& root, const std::string& location) {
  const std::string path = map_path(root, location);
  if (!std::filesystem::is_regular_file(path))
    throw DataError(path + ": map version '" + map_version(root, location) + "' of '" + location + "' is not on disk");
  return read_map_gpkg(path);
}

}  // namespace hoplan::nuplan
