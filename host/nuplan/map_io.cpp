#include "host/nuplan/map_io.h"

#include <proj.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "host/nuplan/sqlite.h"

namespace hoplan::nuplan {

using scene::MapData;
using scene::MapId;
using scene::Point;

// ---------------------------------------------------------------- PROJ
UtmTransform::UtmTransform(int epsg) {
  PJ_CONTEXT* ctx = proj_context_create();
  PJ* raw = proj_create_crs_to_crs(ctx, "EPSG:4326", ("EPSG:" + std::to_string(epsg)).c_str(), nullptr);
  if (!raw) {
    proj_context_destroy(ctx);
    throw DataError("PROJ: no transformation from EPSG:4326 to EPSG:" + std::to_string(epsg));
  }
  // EPSG:4326 is lat/lon by the book; normalise so coordinates go in as lon, lat.
  PJ* norm = proj_normalize_for_visualization(ctx, raw);
  proj_destroy(raw);
  if (!norm) {
    proj_context_destroy(ctx);
    throw DataError("PROJ: cannot normalise axis order for EPSG:" + std::to_string(epsg));
  }
  ctx_ = ctx;
  pj_ = norm;
}

UtmTransform::~UtmTransform() {
  proj_destroy(static_cast<PJ*>(pj_));
  proj_context_destroy(static_cast<PJ_CONTEXT*>(ctx_));
}

void UtmTransform::to_utm(double* x, double* y, size_t n) const {
  proj_trans_generic(static_cast<PJ*>(pj_), PJ_FWD, x, sizeof(double), n, y, sizeof(double), n, nullptr, 0, 0,
                     nullptr, 0, 0);
}
void UtmTransform::to_lonlat(double* x, double* y, size_t n) const {
  proj_trans_generic(static_cast<PJ*>(pj_), PJ_INV, x, sizeof(double), n, y, sizeof(double), n, nullptr, 0, 0,
                     nullptr, 0, 0);
}

// ---------------------------------------------------------------- versions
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

// ---------------------------------------------------------------- geometry blobs
namespace {

struct Geometry {
  std::vector<std::vector<Point>> rings;  // points: one ring of 1; lines: one ring; polygons: outer (+holes)
};

class WkbReader {
 public:
  WkbReader(const unsigned char* p, size_t n, const std::string& where) : p_(p), n_(n), where_(where) {}
  Geometry geometry() {
    Geometry g;
    read_one(g, true);
    return g;
  }

 private:
  [[noreturn]] void bad(const std::string& why) const { throw DataError(where_ + ": bad WKB geometry: " + why); }
  void need(size_t k) const {
    if (pos_ + k > n_) bad("truncated");
  }
  // The next value of T in the geometry's byte order.
  template <class T>
  T read() {
    need(sizeof(T));
    unsigned char b[sizeof(T)];
    std::memcpy(b, p_ + pos_, sizeof(T));
    pos_ += sizeof(T);
    if (!little_) std::reverse(b, b + sizeof(T));
    T v;
    std::memcpy(&v, b, sizeof(T));
    return v;
  }
  std::uint32_t u32() { return read<std::uint32_t>(); }
  double f64() { return read<double>(); }
  void read_one(Geometry& g, bool top) {
    need(1);
    little_ = p_[pos_++] == 1;
    std::uint32_t type = u32();
    int dims = 2;
    if (type & 0x80000000u) dims += 1;  // EWKB Z
    if (type & 0x40000000u) dims += 1;  // EWKB M
    type &= 0x0fffffffu;
    if (type >= 3000) dims = 4, type -= 3000;
    else if (type >= 2000) dims = 3, type -= 2000;
    else if (type >= 1000) dims = 3, type -= 1000;
    auto point = [&]() {
      Point q{f64(), f64()};
      for (int d = 2; d < dims; ++d) f64();
      return q;
    };
    auto ring = [&]() {
      const std::uint32_t k = u32();
      if (k > n_) bad("point count too large");
      std::vector<Point> r(k);
      for (auto& q : r) q = point();
      return r;
    };
    switch (type) {
      case 1: g.rings.push_back({point()}); break;
      case 2: g.rings.push_back(ring()); break;
      case 3: {
        const std::uint32_t nr = u32();
        for (std::uint32_t i = 0; i < nr; ++i) g.rings.push_back(ring());
        break;
      }
      case 4:
      case 5:
      case 6: {
        if (!top) bad("nested multi-geometry");
        const std::uint32_t k = u32();
        // A multi-polygon keeps only its first (largest in nuPlan's maps) polygon's rings.
        for (std::uint32_t i = 0; i < k; ++i) {
          Geometry part;
          read_one(part, false);
          if (i == 0) g = std::move(part);
        }
        break;
      }
      default: bad("unsupported type " + std::to_string(type));
    }
  }
  const unsigned char* p_;
  size_t n_;
  size_t pos_ = 0;
  bool little_ = true;
  std::string where_;
};

// GeoPackage binary: 'GP', version, flags, srs_id, envelope, then WKB.
Geometry parse_gpkg_blob(const std::vector<unsigned char>& b, const std::string& where) {
  if (b.size() < 8 || b[0] != 'G' || b[1] != 'P') throw DataError(where + ": geometry is not a GeoPackage blob");
  const int flags = b[3];
  const int envelope = (flags >> 1) & 7;
  static const int env_doubles[] = {0, 4, 6, 6, 8};
  if (envelope > 4) throw DataError(where + ": bad GeoPackage envelope code");
  if (flags & 0x10) return {};  // empty geometry
  const size_t offset = 8 + 8 * static_cast<size_t>(env_doubles[envelope]);
  if (b.size() < offset) throw DataError(where + ": truncated GeoPackage header");
  return WkbReader(b.data() + offset, b.size() - offset, where).geometry();
}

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
      Geometry g = s.is_null(1) ? Geometry{} : parse_gpkg_blob(s.blob(1), where);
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

// ---------------------------------------------------------------- read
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

// ---------------------------------------------------------------- write
namespace {

void put_u32(std::vector<unsigned char>& b, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) b.push_back(static_cast<unsigned char>(v >> (8 * i)));
}
void put_f64(std::vector<unsigned char>& b, double d) {
  std::uint64_t v;
  std::memcpy(&v, &d, 8);
  for (int i = 0; i < 8; ++i) b.push_back(static_cast<unsigned char>(v >> (8 * i)));
}

// kind: 1 point, 2 line, 3 polygon. Coordinates already lon/lat.
std::vector<unsigned char> gpkg_blob(int kind, const std::vector<Point>& pts) {
  std::vector<unsigned char> b{'G', 'P', 0, 0x03};  // version 0, little endian, xy envelope
  put_u32(b, 4326);
  scene::Aabb box = scene::bounds(pts);
  put_f64(b, box.x0), put_f64(b, box.x1), put_f64(b, box.y0), put_f64(b, box.y1);
  b.push_back(1);
  put_u32(b, static_cast<std::uint32_t>(kind));
  if (kind == 1) {
    put_f64(b, pts[0].x), put_f64(b, pts[0].y);
  } else if (kind == 2) {
    put_u32(b, static_cast<std::uint32_t>(pts.size()));
    for (const Point& p : pts) put_f64(b, p.x), put_f64(b, p.y);
  } else {
    put_u32(b, 1);
    put_u32(b, static_cast<std::uint32_t>(pts.size() + 1));  // closed ring
    for (const Point& p : pts) put_f64(b, p.x), put_f64(b, p.y);
    put_f64(b, pts[0].x), put_f64(b, pts[0].y);
  }
  return b;
}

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
    const auto blob = gpkg_blob(kind, ll);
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
