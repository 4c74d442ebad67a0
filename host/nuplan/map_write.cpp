// Writing nuPlan maps: map.gpkg with nuPlan's layers and columns, geometry in WGS84.
#include <filesystem>
#include <sstream>

#include "host/nuplan/gpkg_geometry.h"
#include "host/nuplan/map_io.h"
#include "host/nuplan/sqlite.h"

namespace hoplan::nuplan {

using scene::MapData;
using scene::MapId;
using scene::Point;

namespace {

std::string fmt_double(double v) {
  std::ostringstream o;
  o.precision(17);
  o << v;
  return o.str();
}

}  // namespace

void write_map_gpkg(const std::string& path, const scene::MapData& m) {
  std::filesystem::remove(path);
  Database db(path, Database::Mode::Create);
  db.exec("PRAGMA application_id = 1196444487; PRAGMA user_version = 10200; PRAGMA journal_mode = OFF;");
  db.exec("BEGIN");
  db.exec(
      "CREATE TABLE gpkg_spatial_ref_sys (srs_name TEXT NOT NULL, srs_id INTEGER PRIMARY KEY, organization TEXT NOT NULL,"
      " organization_coordsys_id INTEGER NOT NULL, definition TEXT NOT NULL, description TEXT);"
      "INSERT INTO gpkg_spatial_ref_sys VALUES ('Undefined Cartesian SRS', -1, 'NONE', -1, 'undefined', NULL),"
      " ('Undefined geographic SRS', 0, 'NONE', 0, 'undefined', NULL),"
      " ('WGS 84 geodetic', 4326, 'EPSG', 4326, 'GEOGCS[\"WGS 84\",DATUM[\"WGS_1984\",SPHEROID[\"WGS 84\",6378137,298.257223563]],"
      "PRIMEM[\"Greenwich\",0],UNIT[\"degree\",0.0174532925199433],AUTHORITY[\"EPSG\",\"4326\"]]', NULL);"
      "CREATE TABLE gpkg_contents (table_name TEXT NOT NULL PRIMARY KEY, data_type TEXT NOT NULL, identifier TEXT UNIQUE,"
      " description TEXT DEFAULT '', last_change DATETIME NOT NULL, min_x DOUBLE, min_y DOUBLE, max_x DOUBLE, max_y DOUBLE,"
      " srs_id INTEGER);"
      "CREATE TABLE gpkg_geometry_columns (table_name TEXT NOT NULL, column_name TEXT NOT NULL, geometry_type_name TEXT NOT NULL,"
      " srs_id INTEGER NOT NULL, z TINYINT NOT NULL, m TINYINT NOT NULL, PRIMARY KEY (table_name, column_name));");
  const UtmTransform utm(m.utm_epsg);
  auto lonlat = [&](std::vector<Point> pts) {
    std::vector<double> xs(pts.size()), ys(pts.size());
    for (size_t i = 0; i < pts.size(); ++i) xs[i] = pts[i].x, ys[i] = pts[i].y;
    utm.to_lonlat(xs.data(), ys.data(), pts.size());
    for (size_t i = 0; i < pts.size(); ++i) pts[i] = {xs[i], ys[i]};
    return pts;
  };

  struct Layer {
    std::string name, type;
    std::string columns;  // "name TYPE, ..." after fid and geom
  };
  scene::Aabb all;
  auto create = [&](const Layer& l) {
    db.exec("CREATE TABLE " + l.name + " (fid INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL, geom " + l.type +
            (l.columns.empty() ? "" : ", " + l.columns) + ")");
    db.exec("INSERT INTO gpkg_geometry_columns VALUES ('" + l.name + "', 'geom', '" + l.type + "', 4326, 0, 0)");
  };
  // Inserts one row; `values` are the extra columns' SQL literals.
  auto insert = [&](const std::string& table, MapId fid, int kind, const std::vector<Point>& pts, const std::string& values) {
    if (pts.empty()) return;
    const auto ll = lonlat(pts);
    for (const Point& p : ll) all.add(p);
    Statement s = db.prepare("INSERT INTO " + table + " VALUES (?, ?" + (values.empty() ? "" : ", " + values) + ")");
    s.bind(1, static_cast<std::int64_t>(fid));
    const auto blob = gpkg::make_blob(kind, ll);
    s.bind_blob(2, blob.data(), static_cast<int>(blob.size()));
    s.step();
  };
  auto opt = [](const std::optional<double>& v) { return v ? fmt_double(*v) : std::string("NULL"); };
  auto opt_id = [](const std::optional<MapId>& v) { return v ? std::to_string(*v) : std::string("NULL"); };

  const std::vector<Layer> layers{
      {"lanes_polygons", "POLYGON",
       "lane_fid INTEGER, lane_group_fid INTEGER, lane_index INTEGER, left_boundary_fid INTEGER, right_boundary_fid INTEGER, "
       "speed_limit_mps REAL"},
      {"lane_groups_polygons", "POLYGON", ""},
      {"lane_connectors", "LINESTRING",
       "exit_lane_fid INTEGER, entry_lane_fid INTEGER, lane_group_connector_fid INTEGER, intersection_fid INTEGER, "
       "speed_limit_mps REAL, traffic_light_stop_line_fids TEXT"},
      {"gen_lane_connectors_scaled_width_polygons", "POLYGON",
       "lane_connector_fid INTEGER, left_boundary_fid INTEGER, right_boundary_fid INTEGER"},
      {"lane_group_connectors", "POLYGON", "from_lane_group_fid INTEGER, to_lane_group_fid INTEGER, intersection_fid INTEGER"},
      {"baseline_paths", "LINESTRING", "lane_fid INTEGER, lane_connector_fid INTEGER"},
      {"boundaries", "LINESTRING", ""},
      {"intersections", "POLYGON", ""},
      {"road_segments", "POLYGON", ""},
      {"generic_drivable_areas", "POLYGON", ""},
      {"carpark_areas", "POLYGON", ""},
      {"walkways", "POLYGON", ""},
      {"crosswalks", "POLYGON", ""},
      {"stop_polygons", "POLYGON", "stop_polygon_type_fid INTEGER"},
      {"traffic_lights", "POINT", ""},
      {"pudo", "POLYGON", ""},
  };
  for (const Layer& l : layers) create(l);

  // Boundaries are looked up by exact line: give each lane/connector side its own fid.
  MapId next_boundary = 1'000'000;
  for (const auto& b : m.boundaries) next_boundary = std::max(next_boundary, b.id + 1);
  for (const auto& b : m.boundaries) insert("boundaries", b.id, 2, b.line, "");
  auto boundary_fid = [&](const scene::Polyline& line) -> std::string {
    if (line.empty()) return "NULL";
    for (const auto& b : m.boundaries)
      if (b.line.size() == line.size() && std::equal(b.line.begin(), b.line.end(), line.begin(),
                                                      [](Point a, Point c) { return a.x == c.x && a.y == c.y; }))
        return std::to_string(b.id);
    const MapId id = next_boundary++;
    insert("boundaries", id, 2, line, "");
    return std::to_string(id);
  };
  MapId baseline_fid = 1;
  for (const auto& l : m.lanes) {
    const std::string lb = boundary_fid(l.left_boundary), rb = boundary_fid(l.right_boundary);
    insert("lanes_polygons", l.id, 3, l.polygon,
           std::to_string(l.id) + ", " + std::to_string(l.roadblock_id) + ", " + std::to_string(l.lane_index) + ", " + lb + ", " + rb +
               ", " + opt(l.speed_limit));
    insert("baseline_paths", baseline_fid++, 2, l.baseline, std::to_string(l.id) + ", NULL");
  }
  for (const auto& c : m.lane_connectors) {
    std::string stops;
    for (MapId s : c.stop_lines) stops += (stops.empty() ? "" : ",") + std::to_string(s);
    insert("lane_connectors", c.id, 2, c.baseline,
           std::to_string(c.from_lane) + ", " + std::to_string(c.to_lane) + ", " + std::to_string(c.roadblock_connector_id) + ", " +
               opt_id(c.intersection_id) + ", " + opt(c.speed_limit) + ", " + (stops.empty() ? "NULL" : "'" + stops + "'"));
    insert("baseline_paths", baseline_fid++, 2, c.baseline, "NULL, " + std::to_string(c.id));
    const std::string lb = boundary_fid(c.left_boundary), rb = boundary_fid(c.right_boundary);
    insert("gen_lane_connectors_scaled_width_polygons", c.id, 3, c.polygon, std::to_string(c.id) + ", " + lb + ", " + rb);
  }
  for (const auto& r : m.roadblocks) insert("lane_groups_polygons", r.id, 3, r.polygon, "");
  for (const auto& r : m.roadblock_connectors)
    insert("lane_group_connectors", r.id, 3, r.polygon,
           std::to_string(r.from_roadblock) + ", " + std::to_string(r.to_roadblock) + ", " + opt_id(r.intersection_id));
  auto areas = [&](const std::string& table, const std::vector<scene::Area>& v) {
    for (const auto& a : v) insert(table, a.id, 3, a.polygon, "");
  };
  areas("intersections", m.intersections);
  areas("road_segments", m.road_segments);
  areas("generic_drivable_areas", m.generic_drivable);
  areas("carpark_areas", m.carparks);
  areas("walkways", m.walkways);
  areas("crosswalks", m.crosswalks);
  areas("pudo", m.pudo);
  for (const auto& s : m.stop_lines) insert("stop_polygons", s.id, 3, s.polygon, std::to_string(static_cast<int>(s.type)));
  for (const auto& t : m.traffic_lights) insert("traffic_lights", t.id, 1, {t.position}, "");

  for (const Layer& l : layers) {
    Statement s = db.prepare("INSERT INTO gpkg_contents VALUES (?, 'features', ?, '', '2021-09-01T00:00:00.000Z', ?, ?, ?, ?, 4326)");
    s.bind(1, l.name).bind(2, l.name);
    if (all.empty()) {  // a map without features (a placeholder location): no extent
      for (int i = 3; i <= 6; ++i) s.bind_null(i);
    } else {
      s.bind(3, all.x0).bind(4, all.y0).bind(5, all.x1).bind(6, all.y1);
    }
    s.step();
  }
  db.exec(
      "CREATE TABLE meta (fid INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL, key TEXT, value TEXT);"
      "INSERT INTO gpkg_contents VALUES ('meta', 'attributes', 'meta', '', '2021-09-01T00:00:00.000Z', NULL, NULL, NULL, NULL, 0);");
  Statement s = db.prepare("INSERT INTO meta (key, value) VALUES (?, ?)");
  for (const auto& [k, v] : std::vector<std::pair<std::string, std::string>>{
           {"projectedCoordSystem", "EPSG:" + std::to_string(m.utm_epsg)},
           {"geographicCoordSystem", "EPSG:4326"},
           {"location", m.location},
           {"version", m.version},
           {"generator", "hoplan synth"}}) {
    s.reset();
    s.bind(1, k).bind(2, v);
    s.step();
  }
  db.exec("COMMIT");
}

}  // namespace hoplan::nuplan
