// Logs and maps round-trip through nuPlan's real schema: what hoplan writes, its
// reader (the same one that reads nuplan-mini) reads back; and every kind of bad
// input gets one error naming the file and the problem.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "host/nuplan/map_io.h"
#include "host/nuplan/scenarios.h"
#include "host/synth/town.h"

namespace hoplan::nuplan {
namespace {

namespace fs = std::filesystem;

fs::path temp_dir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("hoplan_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(MapRoundTrip, EveryLayerSurvivesWgs84AndBack) {
  const synth::Town town = synth::make_town(3);
  const fs::path dir = temp_dir("map");
  const std::string path = (dir / "map.gpkg").string();
  write_map_gpkg(path, town.map);
  const scene::MapData back = read_map_gpkg(path);
  const scene::MapData& m = town.map;
  EXPECT_EQ(back.location, m.location);
  EXPECT_EQ(back.version, m.version);
  EXPECT_EQ(back.utm_epsg, 32611);
  ASSERT_EQ(back.lanes.size(), m.lanes.size());
  ASSERT_EQ(back.lane_connectors.size(), m.lane_connectors.size());
  ASSERT_EQ(back.roadblocks.size(), m.roadblocks.size());
  ASSERT_EQ(back.roadblock_connectors.size(), m.roadblock_connectors.size());
  EXPECT_EQ(back.crosswalks.size(), m.crosswalks.size());
  EXPECT_EQ(back.walkways.size(), m.walkways.size());
  EXPECT_EQ(back.carparks.size(), m.carparks.size());
  EXPECT_EQ(back.pudo.size(), m.pudo.size());
  EXPECT_EQ(back.traffic_lights.size(), m.traffic_lights.size());
  double worst = 0.0;
  for (size_t i = 0; i < m.lanes.size(); ++i) {
    const auto &a = m.lanes[i], &b = back.lanes[i];
    EXPECT_EQ(a.id, b.id);
    EXPECT_EQ(a.roadblock_id, b.roadblock_id);
    EXPECT_EQ(a.lane_index, b.lane_index);
    EXPECT_EQ(a.speed_limit, b.speed_limit);
    ASSERT_EQ(a.polygon.size(), b.polygon.size());
    ASSERT_EQ(a.baseline.size(), b.baseline.size());
    ASSERT_EQ(a.left_boundary.size(), b.left_boundary.size());
    for (size_t k = 0; k < a.polygon.size(); ++k) worst = std::max(worst, scene::distance(a.polygon[k], b.polygon[k]));
    for (size_t k = 0; k < a.baseline.size(); ++k) worst = std::max(worst, scene::distance(a.baseline[k], b.baseline[k]));
  }
  for (size_t i = 0; i < m.lane_connectors.size(); ++i) {
    const auto &a = m.lane_connectors[i], &b = back.lane_connectors[i];
    EXPECT_EQ(a.id, b.id);
    EXPECT_EQ(a.from_lane, b.from_lane);
    EXPECT_EQ(a.to_lane, b.to_lane);
    EXPECT_EQ(a.roadblock_connector_id, b.roadblock_connector_id);
    EXPECT_EQ(a.stop_lines, b.stop_lines);
    EXPECT_EQ(a.intersection_id, b.intersection_id);
    ASSERT_EQ(a.polygon.size(), b.polygon.size());
    for (size_t k = 0; k < a.baseline.size(); ++k) worst = std::max(worst, scene::distance(a.baseline[k], b.baseline[k]));
  }
  for (size_t i = 0; i < m.stop_lines.size(); ++i) EXPECT_EQ(m.stop_lines[i].type, back.stop_lines[i].type);
  EXPECT_LT(worst, 1e-6) << "metres lost through WGS84";  // PROJ's UTM is exact to far below a micrometre
  // The graph rebuilt from the connectors.
  const scene::Map built(back);
  const scene::Map original(town.map);
  for (const auto& l : m.lanes) {
    EXPECT_EQ(built.lane(l.id)->outgoing, original.lane(l.id)->outgoing) << l.id;
    EXPECT_EQ(built.lane(l.id)->incoming, original.lane(l.id)->incoming) << l.id;
  }
}

scene::Frame frame(std::int64_t t, const std::string& token, double x) {
  scene::Frame f;
  f.timestamp_us = t;
  f.token = token;
  f.ego.timestamp_us = t;
  f.ego.rear_axle = {664000.0 + x, 3997000.0, 0.25};
  f.ego.vx = 10.0, f.ego.ax = 0.5, f.ego.ay = -0.1, f.ego.yaw_rate = 0.02;
  scene::TrackedObject o;
  o.track_token = "00000000000000aa";
  o.type = scene::ObjectType::Pedestrian;
  o.center = {664010.0 + x, 3997003.0, 1.0};
  o.length = 0.7, o.width = 0.6, o.height = 1.8, o.vx = 1.2, o.vy = -0.3;
  f.objects.push_back(o);
  f.lights.push_back({4001, scene::LightStatus::Red});
  return f;
}

LogContent small_log(int frames) {
  LogContent log;
  log.info = {"0123456789abcdef", "veh-1", "2021-01-01", 1609459200000000, "2021.01.01.00.00.00_veh-1_00000_00001", "test",
              "us-nv-las-vegas-strip"};
  char tok[17];
  for (int i = 0; i < frames; ++i) {
    std::snprintf(tok, sizeof tok, "%016x", 0x1000 + i);
    log.frames.push_back(frame(1609459200000000 + 50000LL * i, tok, 0.5 * i));
  }
  for (int s = 0; s * 50 < frames; ++s) {
    std::snprintf(tok, sizeof tok, "%016x", 0x9000 + s);
    log.scenes.push_back({tok, "scene-" + std::to_string(1000 + s), s * 50, "", frames - 1, {1001, 3001, 1002}});
  }
  log.tags.push_back({300, "high_magnitude_speed", "00000000000000cc", ""});
  return log;
}

TEST(LogRoundTrip, FramesScenesTagsAndTheScenarioWindow) {
  const fs::path dir = temp_dir("log");
  const std::string path = (dir / "a.db").string();
  const LogContent log = small_log(700);
  write_log(path, log);
  const LogReader r(path);
  EXPECT_EQ(r.info().map_version, "us-nv-las-vegas-strip");
  ASSERT_EQ(r.clock().size(), 700u);
  ASSERT_EQ(r.scenes().size(), 14u);
  EXPECT_EQ(r.scenes()[3].roadblock_ids, (std::vector<scene::MapId>{1001, 3001, 1002}));
  ASSERT_TRUE(r.scenes()[3].goal.has_value());
  EXPECT_NEAR(r.scenes()[3].goal->x, log.frames.back().ego.rear_axle.x, 1e-9);
  const scene::Frame f = r.read_frame(123);
  const scene::Frame& w = log.frames[123];
  EXPECT_EQ(f.token, w.token);
  EXPECT_EQ(f.timestamp_us, w.timestamp_us);
  EXPECT_NEAR(f.ego.rear_axle.x, w.ego.rear_axle.x, 1e-9);
  EXPECT_NEAR(f.ego.rear_axle.heading, 0.25, 1e-12);
  EXPECT_DOUBLE_EQ(f.ego.vx, 10.0);
  EXPECT_DOUBLE_EQ(f.ego.ax, 0.5);
  EXPECT_DOUBLE_EQ(f.ego.yaw_rate, 0.02);
  ASSERT_EQ(f.objects.size(), 1u);
  EXPECT_EQ(f.objects[0].track_token, "00000000000000aa");
  EXPECT_EQ(f.objects[0].type, scene::ObjectType::Pedestrian);
  EXPECT_DOUBLE_EQ(f.objects[0].length, 0.7);
  EXPECT_DOUBLE_EQ(f.objects[0].vy, -0.3);
  ASSERT_EQ(f.lights.size(), 1u);
  EXPECT_EQ(f.lights[0].status, scene::LightStatus::Red);
  // The tag at 15 s (frame 300): window from 12 s to 27 s, every 2nd frame: 151 iterations.
  auto refs = tagged_scenarios(r, ScenarioFilter::challenge());
  ASSERT_EQ(refs.size(), 1u);
  const scene::Scenario s = load_scenario(r, refs[0]);
  EXPECT_EQ(s.frames.size(), 151u);
  EXPECT_EQ(s.frames[0].token, log.frames[240].token);
  EXPECT_EQ(s.frames[30].token, log.frames[300].token);
  EXPECT_EQ(s.history.size(), 21u);
  EXPECT_EQ(s.history.front().token, log.frames[198].token);
  // The expert future after the window (frame 542 on, every 2nd) until the log ends at 700.
  EXPECT_EQ(s.future.size(), 79u);
}

TEST(ScenarioFilters, ValidScenesTypesTokensAndPerTypeLimits) {
  const fs::path dir = temp_dir("filters");
  LogContent log = small_log(700);
  log.tags.clear();
  // Frames 20 (scene 0: invalid), 120 (scene 2), 130 (two tags), 400, 460, 520 (scene 10: valid up to 12).
  log.tags.push_back({20, "high_magnitude_speed", "00000000000000c1", ""});
  log.tags.push_back({120, "high_magnitude_speed", "00000000000000c2", ""});
  log.tags.push_back({130, "on_traffic_light_intersection", "00000000000000c3", ""});
  log.tags.push_back({130, "starting_right_turn", "00000000000000c4", ""});
  log.tags.push_back({400, "high_magnitude_speed", "00000000000000c5", ""});
  log.tags.push_back({460, "high_magnitude_speed", "00000000000000c6", ""});
  log.tags.push_back({650, "high_magnitude_speed", "00000000000000c7", ""});  // scene 13: the last, invalid
  const std::string path = (dir / "b.db").string();
  write_log(path, log);
  const LogReader r(path);
  const auto all = tagged_scenarios(r, ScenarioFilter{});
  ASSERT_EQ(all.size(), 4u);  // 120, 130, 400, 460
  EXPECT_EQ(all[1].type, "starting_right_turn");  // MAX(type) of the two tags
  const auto challenge = tagged_scenarios(r, ScenarioFilter::challenge());
  EXPECT_EQ(challenge.size(), 4u);
  ScenarioFilter f = ScenarioFilter::challenge();
  f.timestamp_threshold_s = 15.0;
  const auto thinned = apply_type_filters(tagged_scenarios(r, f), f);
  // high_magnitude_speed at 6, 20, 23 s: 20 s is within 15 s of 6 s and goes; 23 s stays.
  ASSERT_EQ(thinned.size(), 3u);
  f = ScenarioFilter::challenge();
  f.num_scenarios_per_type = 1;
  EXPECT_EQ(apply_type_filters(tagged_scenarios(r, f), f).size(), 2u);
  f = ScenarioFilter::challenge();
  f.tokens = {log.frames[400].token};
  EXPECT_EQ(tagged_scenarios(r, f).size(), 1u);
  f = ScenarioFilter::challenge();
  f.log_names = {"another_log"};
  EXPECT_TRUE(tagged_scenarios(r, f).empty());
}

TEST(BadInput, EachNamesTheFileAndTheProblem) {
  const fs::path dir = temp_dir("bad");
  const std::string good = (dir / "good.db").string();
  write_log(good, small_log(700));
  // Truncated database.
  {
    const std::string p = (dir / "truncated.db").string();
    fs::copy_file(good, p);
    fs::resize_file(p, 3000);
    const std::string e = error_of([&] { LogReader r(p); });
    EXPECT_NE(e.find("truncated.db"), std::string::npos) << e;
  }
  // Not a database.
  {
    const std::string p = (dir / "text.db").string();
    std::ofstream(p) << "this is not sqlite at all, just some text that is long enough to have a header........";
    const std::string e = error_of([&] { LogReader r(p); });
    EXPECT_NE(e.find("text.db"), std::string::npos) << e;
  }
  // Missing table and missing column.
  {
    const std::string p = (dir / "no_scene.db").string();
    fs::copy_file(good, p);
    Database(p, Database::Mode::Create).exec("DROP TABLE scene");
    const std::string e = error_of([&] { LogReader r(p); });
    EXPECT_NE(e.find("no_scene.db"), std::string::npos) << e;
    EXPECT_NE(e.find("missing table 'scene'"), std::string::npos) << e;
  }
  {
    const std::string p = (dir / "no_column.db").string();
    fs::copy_file(good, p);
    Database(p, Database::Mode::Create).exec("ALTER TABLE ego_pose DROP COLUMN qz");
    const std::string e = error_of([&] { LogReader r(p); });
    EXPECT_NE(e.find("'ego_pose' has no column 'qz'"), std::string::npos) << e;
  }
  // A token of the wrong length.
  {
    const std::string p = (dir / "short_token.db").string();
    fs::copy_file(good, p);
    Database(p, Database::Mode::Create).exec("UPDATE lidar_pc SET token = X'0102' WHERE timestamp = (SELECT min(timestamp) FROM lidar_pc)");
    const std::string e = error_of([&] { LogReader r(p); });
    EXPECT_NE(e.find("lidar_pc.token: token of 2 bytes, expected 8"), std::string::npos) << e;
  }
  // A NaN pose.
  {
    const std::string p = (dir / "nan.db").string();
    fs::copy_file(good, p);
    // SQLite keeps a NaN as NULL; an infinity as itself.
    Database(p, Database::Mode::Create).exec("UPDATE ego_pose SET x = NULL WHERE rowid = 10; UPDATE ego_pose SET vx = 1e999 WHERE rowid = 12");
    const LogReader r(p);
    const std::string e = error_of([&] { r.read_frame(9); });
    EXPECT_NE(e.find("field 'x' is NaN, infinite, NULL or not a number"), std::string::npos) << e;
    EXPECT_NE(e.find("nan.db"), std::string::npos) << e;
    const std::string e2 = error_of([&] { r.read_frame(11); });
    EXPECT_NE(e2.find("field 'vx' is NaN, infinite, NULL or not a number"), std::string::npos) << e2;
    EXPECT_EQ(error_of([&] { r.read_frame(10); }), "");
  }
  // A TEXT 'nan' in a REAL column (sqlite would read it as 0.0).
  {
    const std::string p = (dir / "text_nan.db").string();
    fs::copy_file(good, p);
    Database(p, Database::Mode::Create).exec("UPDATE ego_pose SET y = 'nan' WHERE rowid = 14");
    const LogReader r(p);
    const std::string e = error_of([&] { r.read_frame(13); });
    EXPECT_NE(e.find("field 'y' is NaN, infinite, NULL or not a number"), std::string::npos) << e;
  }
  // Goal poses deleted: the scenario is dropped by remove_invalid_goals, and named.
  {
    const std::string p = (dir / "no_goal.db").string();
    fs::copy_file(good, p);
    Database(p, Database::Mode::Create).exec("DELETE FROM ego_pose WHERE token IN (SELECT goal_ego_pose_token FROM scene)");
    const LogReader r(p);
    std::vector<std::string> dropped;
    EXPECT_TRUE(tagged_scenarios(r, ScenarioFilter::challenge(), &dropped).empty());
    ASSERT_EQ(dropped.size(), 1u);
    EXPECT_NE(dropped[0].find("no_goal: "), std::string::npos) << dropped[0];
    EXPECT_NE(dropped[0].find("goal ego_pose is missing"), std::string::npos) << dropped[0];
    ScenarioFilter keep = ScenarioFilter::challenge();
    keep.remove_invalid_goals = false;
    EXPECT_EQ(tagged_scenarios(r, keep).size(), 1u);
  }
  // A log copied under a second name: its tokens are in two logs, an error naming both.
  {
    const std::string copy = (dir / "copy.db").string();
    fs::copy_file(good, copy);
    const Dataset d{dir.string(), (dir / "maps").string(), {good, copy}};
    const std::string e = error_of([&] { find_scenarios(d, ScenarioFilter::challenge()); });
    EXPECT_NE(e.find("is in two logs"), std::string::npos) << e;
    EXPECT_NE(e.find("good.db"), std::string::npos) << e;
    EXPECT_NE(e.find("copy.db"), std::string::npos) << e;
  }
  // An empty route.
  {
    const std::string p = (dir / "empty_route.db").string();
    fs::copy_file(good, p);
    Database(p, Database::Mode::Create).exec("UPDATE scene SET roadblock_ids = ''");
    const LogReader r(p);
    const auto refs = tagged_scenarios(r, ScenarioFilter::challenge());
    ASSERT_EQ(refs.size(), 1u);
    const std::string e = error_of([&] { load_scenario(r, refs[0]); });
    EXPECT_NE(e.find("route (roadblock_ids) is empty"), std::string::npos) << e;
  }
  // A map version not on disk.
  {
    const fs::path maps = dir / "maps";
    fs::create_directories(maps);
    std::ofstream(maps / "nuplan-maps-v1.0.json") << R"({"us-nv-las-vegas-strip": {"version": "9.99.9999", "layers": {}}})";
    const std::string e = error_of([&] { read_map(maps.string(), "us-nv-las-vegas-strip"); });
    EXPECT_NE(e.find("9.99.9999"), std::string::npos) << e;
    EXPECT_NE(e.find("not on disk"), std::string::npos) << e;
    const std::string e2 = error_of([&] { read_map(maps.string(), "sg-one-north"); });
    EXPECT_NE(e2.find("no entry for map location 'sg-one-north'"), std::string::npos) << e2;
  }
  // A map whose meta layer lacks the UTM CRS, and a corrupt geometry.
  {
    const std::string p = (dir / "map.gpkg").string();
    write_map_gpkg(p, synth::make_town(1).map);
    const std::string q = (dir / "bad_geom.gpkg").string();
    fs::copy_file(p, q);
    Database(q, Database::Mode::Create).exec("UPDATE lanes_polygons SET geom = X'4750000300000000' WHERE fid = 100001");
    const std::string e = error_of([&] { read_map_gpkg(q); });
    EXPECT_NE(e.find("bad_geom.gpkg: layer 'lanes_polygons' fid 100001"), std::string::npos) << e;
    const std::string empty = (dir / "empty.gpkg").string();
    std::ofstream{empty};
    const std::string e0 = error_of([&] { read_map_gpkg(empty); });
    EXPECT_NE(e0.find("empty.gpkg: an empty file (0 bytes), not a GeoPackage"), std::string::npos) << e0;
    Database(p, Database::Mode::Create).exec("DELETE FROM meta WHERE key = 'projectedCoordSystem'");
    const std::string e2 = error_of([&] { read_map_gpkg(p); });
    EXPECT_NE(e2.find("projectedCoordSystem"), std::string::npos) << e2;
  }
  // fuzz_map_gpkg's first finding: a latitude PROJ cannot project gave inf coordinates
  // (and undefined behaviour sizing the map's grid); now an error naming layer and fid.
  {
    const std::string e = error_of([] { read_map_gpkg(std::string(HOPLAN_FIXTURES) + "/../fuzz/corpus/map_gpkg/regression-unprojectable-latitude.gpkg"); });
    EXPECT_NE(e.find("does not project to the map's UTM zone"), std::string::npos) << e;
    EXPECT_NE(e.find("fid"), std::string::npos) << e;
  }
  // fuzz_map_gpkg's slow inputs: maps spread over thousands of kilometres, whose wide
  // objects the grid listed in millions of cells; now kept apart (test_map.cpp).
  for (const char* name : {"regression-slow-far-flung-1.gpkg", "regression-slow-far-flung-2.gpkg"}) {
    const scene::Map map(read_map_gpkg(std::string(HOPLAN_FIXTURES) + "/../fuzz/corpus/map_gpkg/" + name));
    EXPECT_GE(map.wide_objects(), 1u) << name;
    EXPECT_LE(map.indexed_cell_entries(), 20'000'000u) << name;
  }
  EXPECT_NE(error_of([] { token_blob("abc"); }).find("expected 16 hex characters"), std::string::npos);
  EXPECT_NE(error_of([] { open_dataset("/nonexistent/dir"); }).find("no such directory"), std::string::npos);
}

}  // namespace
}  // namespace hoplan::nuplan
