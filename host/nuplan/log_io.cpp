#include "host/nuplan/log_io.h"

#include <cmath>
#include <filesystem>
#include <map>
#include <sstream>

namespace hoplan::nuplan {

using scene::Frame;

double quaternion_yaw(double qw, double qx, double qy, double qz) {
  return std::atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz));
}

namespace {
std::vector<scene::MapId> parse_route(const std::string& s, const std::string& where) {
  std::vector<scene::MapId> out;
  std::istringstream in(s);  // space-separated in the devkit's code (the docs say commas)
  std::string tok;
  while (in >> tok) {
    for (std::string part; !tok.empty();) {
      const auto comma = tok.find(',');
      part = tok.substr(0, comma);
      tok = comma == std::string::npos ? "" : tok.substr(comma + 1);
      if (part.empty()) continue;
      try {
        size_t used = 0;
        out.push_back(std::stoll(part, &used));
        if (used != part.size()) throw std::invalid_argument(part);
      } catch (...) {
        throw DataError(where + ": roadblock id '" + part + "' is not an integer");
      }
    }
  }
  return out;
}

void check_token(const std::vector<unsigned char>& b, const std::string& where) {
  if (b.size() != 8) throw DataError(where + ": token of " + std::to_string(b.size()) + " bytes, expected 8");
}
}  // namespace

LogReader::LogReader(const std::string& path) : db_(path, Database::Mode::ReadOnly) {
  db_.require_columns("log", {"token", "vehicle_name", "date", "timestamp", "logfile", "location", "map_version"});
  db_.require_columns("lidar_pc", {"token", "ego_pose_token", "scene_token", "timestamp"});
  db_.require_columns("ego_pose", {"token", "timestamp", "x", "y", "qw", "qx", "qy", "qz", "vx", "vy", "acceleration_x",
                                   "acceleration_y", "angular_rate_z"});
  db_.require_columns("lidar_box", {"lidar_pc_token", "track_token", "x", "y", "width", "length", "height", "vx", "vy", "yaw"});
  db_.require_columns("track", {"token", "category_token"});
  db_.require_columns("category", {"token", "name"});
  db_.require_columns("scene", {"token", "name", "goal_ego_pose_token", "roadblock_ids"});
  db_.require_columns("scenario_tag", {"lidar_pc_token", "type", "agent_track_token"});
  db_.require_columns("traffic_light_status", {"lidar_pc_token", "lane_connector_id", "status"});

  {
    Statement s = db_.prepare("SELECT token, vehicle_name, date, timestamp, logfile, location, map_version FROM log");
    if (!s.step()) throw DataError(path + ": table 'log' is empty");
    const auto tok = s.blob(0);
    check_token(tok, path + ": log.token");
    info_ = {token_hex(tok), s.text(1), s.text(2), s.int64(3), s.text(4), s.text(5), s.text(6)};
    if (info_.map_version.empty()) throw DataError(path + ": log.map_version is empty (the map name is needed)");
  }
  {
    std::map<std::string, int> scene_index;
    Statement s = db_.prepare(
        "SELECT s.token, s.name, s.goal_ego_pose_token, s.roadblock_ids, e.x, e.y, e.qw, e.qx, e.qy, e.qz FROM scene AS s "
        "LEFT OUTER JOIN ego_pose AS e ON e.token = s.goal_ego_pose_token ORDER BY s.name ASC");
    while (s.step()) {
      SceneRecord r;
      const auto tok = s.blob(0);
      check_token(tok, path + ": scene.token");
      r.token = token_hex(tok);
      r.name = s.text(1);
      if (!s.is_null(2)) r.goal_ego_pose_token = token_hex(s.blob(2));
      r.roadblock_ids = parse_route(s.text(3), path + ": scene '" + r.name + "' roadblock_ids");
      if (!s.is_null(4)) {
        const double x = s.real(4), y = s.real(5);
        for (int c = 4; c <= 9; ++c)
          if (!s.is_number(c)) throw DataError(path + ": scene '" + r.name + "' goal ego_pose holds a value that is not a number");
        if (!std::isfinite(x) || !std::isfinite(y)) throw DataError(path + ": scene '" + r.name + "' goal ego_pose is not finite");
        r.goal = scene::Pose{x, y, quaternion_yaw(s.real(6), s.real(7), s.real(8), s.real(9))};
      }
      scene_index[r.token] = static_cast<int>(scenes_.size());
      scenes_.push_back(std::move(r));
    }
    Statement c = db_.prepare("SELECT token, timestamp, scene_token, ego_pose_token FROM lidar_pc ORDER BY timestamp ASC");
    while (c.step()) {
      const auto tok = c.blob(0);
      check_token(tok, path + ": lidar_pc.token");
      ClockEntry e{token_hex(tok), c.int64(1), -1};
      if (!c.is_null(2)) {
        const auto it = scene_index.find(token_hex(c.blob(2)));
        if (it != scene_index.end()) e.scene = it->second;
      }
      clock_.push_back(std::move(e));
      ego_pose_token_.push_back(token_hex(c.blob(3)));
    }
    if (clock_.empty()) throw DataError(path + ": table 'lidar_pc' is empty");
  }
  {
    std::map<std::string, int> frame_index;
    for (size_t i = 0; i < clock_.size(); ++i) frame_index[clock_[i].token] = static_cast<int>(i);
    Statement s = db_.prepare("SELECT lidar_pc_token, type, agent_track_token FROM scenario_tag");
    while (s.step()) {
      const auto it = frame_index.find(token_hex(s.blob(0)));
      if (it == frame_index.end()) continue;  // a tag of a lidar_pc not in this log
      tags_.push_back({it->second, s.text(1), s.is_null(2) ? std::string() : token_hex(s.blob(2))});
    }
  }
}

scene::EgoState LogReader::read_ego(const std::string& ego_token, std::int64_t timestamp, const std::string& where) const {
  Statement s = db_.prepare(
      "SELECT x, y, qw, qx, qy, qz, vx, vy, acceleration_x, acceleration_y, angular_rate_z FROM ego_pose WHERE token = ?");
  const auto blob = token_blob(ego_token);
  s.bind_blob(1, blob.data(), 8);
  if (!s.step()) throw DataError(where + ": ego_pose " + ego_token + " is missing");
  // SQLite stores a NaN as NULL: both are a bad pose, and so is text ('nan' reads as 0.0).
  static const char* names[] = {"x", "y", "qw", "qx", "qy", "qz", "vx", "vy", "acceleration_x", "acceleration_y", "angular_rate_z"};
  for (int c = 0; c < 11; ++c)
    if (!s.is_number(c) || !std::isfinite(s.real(c)))
      throw DataError(where + ": ego_pose " + ego_token + " field '" + names[c] + "' is NaN, infinite, NULL or not a number");
  scene::EgoState e;
  e.timestamp_us = timestamp;  // the lidar_pc time, as the devkit uses
  e.rear_axle = {s.real(0), s.real(1), quaternion_yaw(s.real(2), s.real(3), s.real(4), s.real(5))};
  e.vx = s.real(6), e.vy = s.real(7), e.ax = s.real(8), e.ay = s.real(9), e.yaw_rate = s.real(10);
  return e;
}

Frame LogReader::read_frame(int index) const {
  const ClockEntry& c = clock_.at(static_cast<size_t>(index));
  const std::string where = path() + ": lidar_pc " + c.token;
  Frame f;
  f.timestamp_us = c.timestamp_us;
  f.token = c.token;
  f.ego = read_ego(ego_pose_token_[static_cast<size_t>(index)], c.timestamp_us, where);
  const auto blob = token_blob(c.token);
  Statement b = db_.prepare(
      "SELECT c.name, lb.x, lb.y, lb.yaw, lb.width, lb.length, lb.height, lb.vx, lb.vy, lb.track_token FROM lidar_box AS lb "
      "INNER JOIN track AS t ON t.token = lb.track_token INNER JOIN category AS c ON c.token = t.category_token "
      "WHERE lb.lidar_pc_token = ? ORDER BY lb.track_token");
  b.bind_blob(1, blob.data(), 8);
  while (b.step()) {
    scene::TrackedObject o;
    const auto type = scene::object_type_from_category(b.text(0));
    o.type = type ? *type : scene::ObjectType::GenericObject;
    o.center = {b.real(1), b.real(2), b.real(3)};
    for (int col = 1; col <= 5; ++col)
      if (!b.is_number(col))
        throw DataError(where + ": a lidar_box of track " + token_hex(b.blob(9)) + " has a NULL (or NaN) or non-numeric pose or size");
    for (int col = 7; col <= 8; ++col)
      if (!b.is_null(col) && !b.is_number(col))
        throw DataError(where + ": a lidar_box of track " + token_hex(b.blob(9)) + " has a non-numeric velocity");
    o.width = b.real(4), o.length = b.real(5), o.height = b.real(6);
    o.vx = b.is_null(7) ? 0.0 : b.real(7), o.vy = b.is_null(8) ? 0.0 : b.real(8);
    o.track_token = token_hex(b.blob(9));
    for (double v : {o.center.x, o.center.y, o.center.heading, o.width, o.length})
      if (!std::isfinite(v)) throw DataError(where + ": a lidar_box of track " + o.track_token + " has an infinite pose or size");
    if (!std::isfinite(o.vx) || !std::isfinite(o.vy)) o.vx = o.vy = 0.0;  // NN velocity may be missing
    f.objects.push_back(std::move(o));
  }
  Statement t = db_.prepare("SELECT lane_connector_id, status FROM traffic_light_status WHERE lidar_pc_token = ? ORDER BY lane_connector_id");
  t.bind_blob(1, blob.data(), 8);
  while (t.step()) {
    const auto st = scene::light_status_from_name(t.text(1));
    f.lights.push_back({t.int64(0), st ? *st : scene::LightStatus::Unknown});
  }
  return f;
}

std::vector<Frame> LogReader::read_frames(int begin, int end, int step) const {
  std::vector<Frame> out;
  for (int i = begin; i < end; i += step) out.push_back(read_frame(i));
  return out;
}

// ---------------------------------------------------------------- write
void write_log(const std::string& path, const LogContent& log) {
  std::filesystem::remove(path);
  Database db(path, Database::Mode::Create);
  // One transaction, no journal, and a page cache that holds the whole log (a 40 s log of a
  // busy town is ~25 MB): pages are written once instead of spilled and read back.
  db.exec("PRAGMA journal_mode = OFF; PRAGMA synchronous = OFF; PRAGMA cache_size = -65536; PRAGMA temp_store = MEMORY; BEGIN;");
  db.exec(
      "CREATE TABLE log (token BLOB NOT NULL, vehicle_name VARCHAR(64), date VARCHAR(64), timestamp INTEGER, logfile VARCHAR(64), "
      "location VARCHAR(64), map_version VARCHAR(64), PRIMARY KEY (token));"
      "CREATE TABLE ego_pose (token BLOB NOT NULL, timestamp INTEGER, x FLOAT, y FLOAT, z FLOAT, qw FLOAT, qx FLOAT, qy FLOAT, "
      "qz FLOAT, vx FLOAT, vy FLOAT, vz FLOAT, acceleration_x FLOAT, acceleration_y FLOAT, acceleration_z FLOAT, angular_rate_x FLOAT, "
      "angular_rate_y FLOAT, angular_rate_z FLOAT, epsg INTEGER, log_token BLOB NOT NULL, PRIMARY KEY (token));"
      "CREATE TABLE lidar (token BLOB NOT NULL, log_token BLOB NOT NULL, channel VARCHAR(64), model VARCHAR(64), translation BLOB, "
      "rotation BLOB, PRIMARY KEY (token));"
      "CREATE TABLE camera (token BLOB NOT NULL, log_token BLOB NOT NULL, channel VARCHAR(64), model VARCHAR(64), translation BLOB, "
      "rotation BLOB, intrinsic BLOB, distortion BLOB, width INTEGER, height INTEGER, PRIMARY KEY (token));"
      "CREATE TABLE scene (token BLOB NOT NULL, log_token BLOB NOT NULL, name TEXT, goal_ego_pose_token BLOB, roadblock_ids TEXT, "
      "PRIMARY KEY (token));"
      "CREATE TABLE lidar_pc (token BLOB NOT NULL, next_token BLOB, prev_token BLOB, ego_pose_token BLOB NOT NULL, lidar_token BLOB NOT "
      "NULL, scene_token BLOB, filename VARCHAR(128), timestamp INTEGER, PRIMARY KEY (token));"
      "CREATE TABLE image (token BLOB NOT NULL, next_token BLOB, prev_token BLOB, ego_pose_token BLOB NOT NULL, camera_token BLOB NOT "
      "NULL, filename_jpg VARCHAR(128), timestamp INTEGER, PRIMARY KEY (token));"
      "CREATE TABLE category (token BLOB NOT NULL, name VARCHAR(64), description TEXT, PRIMARY KEY (token));"
      "CREATE TABLE track (token BLOB NOT NULL, category_token BLOB NOT NULL, width FLOAT, length FLOAT, height FLOAT, PRIMARY KEY "
      "(token));"
      "CREATE TABLE lidar_box (token BLOB NOT NULL, lidar_pc_token BLOB NOT NULL, track_token BLOB NOT NULL, next_token BLOB, "
      "prev_token BLOB, x FLOAT, y FLOAT, z FLOAT, width FLOAT, length FLOAT, height FLOAT, vx FLOAT, vy FLOAT, vz FLOAT, yaw FLOAT, "
      "confidence FLOAT, PRIMARY KEY (token));"
      "CREATE TABLE scenario_tag (token BLOB NOT NULL, lidar_pc_token BLOB NOT NULL, type TEXT, agent_track_token BLOB, PRIMARY KEY "
      "(token));"
      "CREATE TABLE traffic_light_status (token BLOB NOT NULL, lidar_pc_token BLOB NOT NULL, lane_connector_id INTEGER, status "
      "VARCHAR(8), PRIMARY KEY (token));");

  // Derived tokens: a 64-bit mix of the log token and a purpose/index, deterministic.
  const auto log_blob = token_blob(log.info.token);
  std::uint64_t seed = 0;
  for (unsigned char b : log_blob) seed = seed * 257 + b;
  // Row tokens: 4 bytes hashed from the log's seed and the row kind, then the row's index
  // big-endian, so that a kind's tokens ascend and each insert appends to its primary-key
  // index instead of landing at a random page of it.
  auto derived = [&](std::uint64_t kind, std::uint64_t i) {
    std::uint64_t z = seed ^ (kind * 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    std::vector<unsigned char> b(8);
    for (int k = 0; k < 4; ++k) b[static_cast<size_t>(k)] = static_cast<unsigned char>(z >> (8 * k));
    for (int k = 0; k < 4; ++k) b[static_cast<size_t>(4 + k)] = static_cast<unsigned char>(i >> (8 * (3 - k)));
    return b;
  };
  auto bind_tok = [](Statement& s, int i, const std::vector<unsigned char>& b) { s.bind_blob(i, b.data(), 8); };

  {
    Statement s = db.prepare("INSERT INTO log VALUES (?, ?, ?, ?, ?, ?, ?)");
    bind_tok(s, 1, log_blob);
    s.bind(2, log.info.vehicle_name).bind(3, log.info.date).bind(4, log.info.timestamp_us).bind(5, log.info.logfile);
    s.bind(6, log.info.location).bind(7, log.info.map_version);
    s.step();
  }
  const auto lidar_tok = derived(1, 0);
  {
    Statement s = db.prepare("INSERT INTO lidar VALUES (?, ?, 'MergedPointCloud', 'MergedPointCloud', NULL, NULL)");
    bind_tok(s, 1, lidar_tok), bind_tok(s, 2, log_blob);
    s.step();
  }
  std::map<scene::ObjectType, std::vector<unsigned char>> categories;
  {
    Statement s = db.prepare("INSERT INTO category VALUES (?, ?, ?)");
    for (int t = 0; t <= 6; ++t) {
      const auto type = static_cast<scene::ObjectType>(t);
      categories[type] = derived(2, static_cast<std::uint64_t>(t));
      s.reset();
      bind_tok(s, 1, categories[type]);
      s.bind(2, std::string(scene::category_name(type))).bind(3, std::string(scene::category_name(type)) + " (hoplan synth)");
      s.step();
    }
  }
  // Scenes and the frame -> scene map.
  std::vector<std::vector<unsigned char>> scene_tok(log.scenes.size());
  std::vector<int> frame_scene(log.frames.size(), -1);
  for (size_t k = 0; k < log.scenes.size(); ++k) {
    scene_tok[k] = token_blob(log.scenes[k].token);
    const int end = k + 1 < log.scenes.size() ? log.scenes[k + 1].first_frame : static_cast<int>(log.frames.size());
    for (int i = log.scenes[k].first_frame; i < end; ++i) frame_scene[static_cast<size_t>(i)] = static_cast<int>(k);
  }
  auto ego_tok = [&](size_t i) { return derived(3, i); };
  {
    Statement s = db.prepare("INSERT INTO scene VALUES (?, ?, ?, ?, ?)");
    for (size_t k = 0; k < log.scenes.size(); ++k) {
      const auto& sc = log.scenes[k];
      std::string route;
      for (auto id : sc.roadblock_ids) route += (route.empty() ? "" : " ") + std::to_string(id);
      s.reset();
      bind_tok(s, 1, scene_tok[k]), bind_tok(s, 2, log_blob);
      s.bind(3, sc.name);
      if (sc.goal_frame >= 0) bind_tok(s, 4, ego_tok(static_cast<size_t>(sc.goal_frame)));
      else s.bind_null(4);
      s.bind(5, route);
      s.step();
    }
  }
  std::map<std::string, const scene::TrackedObject*> tracks;
  Statement ego = db.prepare("INSERT INTO ego_pose VALUES (?, ?, ?, ?, 0.0, ?, 0.0, 0.0, ?, ?, ?, 0.0, ?, ?, 0.0, 0.0, 0.0, ?, ?, ?)");
  Statement pc = db.prepare("INSERT INTO lidar_pc VALUES (?, ?, ?, ?, ?, ?, ?, ?)");
  Statement box = db.prepare("INSERT INTO lidar_box VALUES (?, ?, ?, NULL, NULL, ?, ?, 0.0, ?, ?, ?, ?, ?, 0.0, ?, 1.0)");
  Statement tl = db.prepare("INSERT INTO traffic_light_status VALUES (?, ?, ?, ?)");
  std::uint64_t box_i = 0, tl_i = 0;
  const int epsg = 32611;
  for (size_t i = 0; i < log.frames.size(); ++i) {
    const Frame& f = log.frames[i];
    const auto tok = token_blob(f.token);
    const auto& e = f.ego;
    ego.reset();
    bind_tok(ego, 1, ego_tok(i));
    ego.bind(2, f.timestamp_us).bind(3, e.rear_axle.x).bind(4, e.rear_axle.y);
    ego.bind(5, std::cos(0.5 * e.rear_axle.heading)).bind(6, std::sin(0.5 * e.rear_axle.heading));
    ego.bind(7, e.vx).bind(8, e.vy).bind(9, e.ax).bind(10, e.ay).bind(11, e.yaw_rate);
    ego.bind(12, static_cast<std::int64_t>(epsg));
    bind_tok(ego, 13, log_blob);
    ego.step();
    pc.reset();
    bind_tok(pc, 1, tok);
    if (i + 1 < log.frames.size()) bind_tok(pc, 2, token_blob(log.frames[i + 1].token));
    else pc.bind_null(2);
    if (i > 0) bind_tok(pc, 3, token_blob(log.frames[i - 1].token));
    else pc.bind_null(3);
    bind_tok(pc, 4, ego_tok(i)), bind_tok(pc, 5, lidar_tok);
    if (frame_scene[i] >= 0) bind_tok(pc, 6, scene_tok[static_cast<size_t>(frame_scene[i])]);
    else pc.bind_null(6);
    pc.bind(7, "MergedPointCloud/" + f.token + ".pcd").bind(8, f.timestamp_us);
    pc.step();
    for (const auto& o : f.objects) {
      tracks.emplace(o.track_token, &o);
      box.reset();
      bind_tok(box, 1, derived(4, box_i++)), bind_tok(box, 2, tok), bind_tok(box, 3, token_blob(o.track_token));
      box.bind(4, o.center.x).bind(5, o.center.y).bind(6, o.width).bind(7, o.length).bind(8, o.height);
      box.bind(9, o.vx).bind(10, o.vy).bind(11, o.center.heading);
      box.step();
    }
    for (const auto& l : f.lights) {
      tl.reset();
      bind_tok(tl, 1, derived(5, tl_i++)), bind_tok(tl, 2, tok);
      tl.bind(3, static_cast<std::int64_t>(l.lane_connector_id)).bind(4, std::string(scene::light_status_name(l.status)));
      tl.step();
    }
  }
  {
    Statement s = db.prepare("INSERT INTO track VALUES (?, ?, ?, ?, ?)");
    for (const auto& [tok, o] : tracks) {
      s.reset();
      bind_tok(s, 1, token_blob(tok)), bind_tok(s, 2, categories[o->type]);
      s.bind(3, o->width).bind(4, o->length).bind(5, o->height);
      s.step();
    }
  }
  {
    Statement s = db.prepare("INSERT INTO scenario_tag VALUES (?, ?, ?, ?)");
    for (const auto& t : log.tags) {
      s.reset();
      bind_tok(s, 1, token_blob(t.token)), bind_tok(s, 2, token_blob(log.frames.at(static_cast<size_t>(t.frame)).token));
      s.bind(3, t.type);
      if (t.agent_track_token.empty()) s.bind_null(4);
      else bind_tok(s, 4, token_blob(t.agent_track_token));
      s.step();
    }
  }
  db.exec(
      "CREATE INDEX idx_lidar_pc_timestamp ON lidar_pc (timestamp);"
      "CREATE INDEX idx_lidar_pc_scene ON lidar_pc (scene_token);"
      "CREATE INDEX idx_lidar_box_lidar_pc ON lidar_box (lidar_pc_token);"
      "CREATE INDEX idx_lidar_box_track ON lidar_box (track_token);"
      "CREATE INDEX idx_traffic_light_status_lidar_pc ON traffic_light_status (lidar_pc_token);"
      "CREATE INDEX idx_scenario_tag_lidar_pc ON scenario_tag (lidar_pc_token);"
      "CREATE INDEX idx_ego_pose_timestamp ON ego_pose (timestamp);"
      "COMMIT;");
}

}  // namespace hoplan::nuplan
