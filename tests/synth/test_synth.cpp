// The synthetic world: the town's geometry, closed-form motion, and a generated suite
// read back through the nuPlan reader: every type's trigger at its tag, a clean expert,
// byte-identical files for the same seed, and no partial output on failure.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <set>

#include "host/nuplan/map_io.h"
#include "host/nuplan/scenarios.h"
#include "host/scene/vehicle.h"
#include "host/synth/expert_check.h"
#include "host/synth/scenario_types.h"
#include "host/synth/suite.h"

namespace hoplan::synth {
namespace {

namespace fs = std::filesystem;
using scene::MapId;

TEST(Town, ConnectorsJoinTheirLanesAndTheGraphIsComplete) {
  const Town t = make_town(5);
  const scene::Map map(t.map);
  // Signalised: straight per lane (3, 3, 2, 2) plus one left and one right per approach;
  // unsignalised: the same with (1, 1, 2, 2) lanes.
  EXPECT_EQ(t.map.lane_connectors.size(), (3u + 3u + 2u + 2u + 8u) + (1u + 1u + 2u + 2u + 8u));
  EXPECT_EQ(t.map.roadblock_connectors.size(), 24u);
  EXPECT_EQ(t.map.intersections.size(), 2u);
  for (const auto& c : t.map.lane_connectors) {
    const scene::Lane* from = map.lane(c.from_lane);
    const scene::Lane* to = map.lane(c.to_lane);
    ASSERT_TRUE(from && to);
    EXPECT_LT(scene::distance(from->baseline.back(), c.baseline.front()), 1e-9);
    EXPECT_LT(scene::distance(to->baseline.front(), c.baseline.back()), 1e-9);
    EXPECT_EQ(c.has_traffic_light(), c.intersection_id == 7001);
    const auto* rbc = map.roadblock_connector(c.roadblock_connector_id);
    ASSERT_NE(rbc, nullptr);
    EXPECT_EQ(rbc->from_roadblock, from->roadblock_id);
    EXPECT_EQ(rbc->to_roadblock, to->roadblock_id);
  }
  // Lanes are lane_width wide: a point half a lane right of a baseline lies in the next lane.
  const auto& west = t.arms[0];
  const scene::Lane* l0 = map.lane(west.inbound_lanes[0]);
  const scene::Pose p = scene::pose_at(l0->baseline, 50.0);
  const scene::Point right = scene::to_global(p, {0.0, -t.lane_width});
  ASSERT_NE(map.lane_at(right), nullptr);
  EXPECT_EQ(map.lane_at(right)->id, west.inbound_lanes[1]);
  EXPECT_TRUE(map.in_drivable_area(p.point()));
  EXPECT_GT(map.distance_to_drivable_area(scene::to_global(p, {0.0, 4 * t.lane_width + 5.0})), 1.0);
}

// The ego on a route, at arc s0 with speed v0, wishing to drive at `desired`.
VehicleSpec ego_on(std::vector<MapId> route, double s0, double v0, double desired) {
  VehicleSpec ego;
  ego.token = "00000000000000e0";
  ego.is_ego = true;
  ego.route = std::move(route);
  ego.s0 = s0, ego.v0 = v0, ego.desired_speed = desired;
  return ego;
}

TEST(World, ACarAtConstantSpeedCoversSpeedTimesTime) {
  const Town t = make_town(5);
  const scene::Map map(t.map);
  WorldSpec w;
  // At the limit of its own wish: IDM's a = 0.
  w.vehicles.push_back(ego_on({t.arms[0].inbound_lanes[1]}, 20.0, 10.0, 10.0));
  w.duration_s = 2.05;
  const SimulatedWorld out = simulate(map, w);
  ASSERT_EQ(out.frames.size(), 41u);
  const double moved = scene::distance(out.frames[40].ego.rear_axle.point(), out.frames[0].ego.rear_axle.point());
  EXPECT_NEAR(moved, 20.0, 1e-6);  // 10 m/s for 2 s
  EXPECT_EQ(out.frames[40].timestamp_us, 2'000'000);
}

TEST(World, ACarStopsAtARedLightBehindTheStopLine) {
  const Town t = make_town(5);
  const scene::Map map(t.map);
  WorldSpec w;
  const scene::MapId lane = t.arms[0].inbound_lanes[1];
  const double lane_length = scene::polyline_length(map.lane(lane)->baseline);
  const VehicleSpec ego =
      ego_on({lane, t.lane_connector.at({lane, t.arms[1].outbound_lanes[1]}), t.arms[1].outbound_lanes[1]}, lane_length - 80.0, 10.0, 12.0);
  w.vehicles.push_back(ego);
  w.duration_s = 20.0;  // no phase: every signalised connector is red
  const SimulatedWorld out = simulate(map, w);
  const scene::Frame& last = out.frames.back();
  EXPECT_LT(last.ego.speed(), 1e-9);
  // The front bumper waits 4.5 m (+0.3 margin) before the connector, behind the stop line 3-4 m before it.
  const scene::Point front = scene::to_global(last.ego.rear_axle, {scene::kPacifica.front_length, 0.0});
  const double to_end = lane_length - scene::project(map.lane(lane)->baseline, front).arc;
  EXPECT_GT(to_end, 4.0);
  EXPECT_LT(to_end, 5.5);
  const ExpertReport r = check_expert(map, out.frames);
  EXPECT_TRUE(r.comfortable()) << r.summary();
  EXPECT_EQ(light_at(w, ego.route[1], 3.0), scene::LightStatus::Red);
}

TEST(World, AtAStopSignACarStopsWaitsAndYieldsToThePriorityRoad) {
  const Town t = make_town(5);
  const scene::Map map(t.map);
  ASSERT_EQ(t.stop_signs.size(), 2u);
  for (const MapId id : t.stop_signs) EXPECT_EQ(map.stop_line(id)->type, scene::StopLineType::StopSign);
  WorldSpec w;
  // The ego drives north on the priority road through the unsignalised junction.
  const MapId n_lane = t.arms[3].outbound_lanes[1];
  const MapId beyond = t.north_beyond.outbound_lanes[1];
  w.vehicles.push_back(ego_on({n_lane, t.lane_connector.at({n_lane, beyond}), beyond}, 10.0, 10.0, 10.0));
  // A minor-road car reaches its stop line at about the same time.
  VehicleSpec minor;
  minor.token = "00000000000000a1";
  const MapId in = t.minor_west.inbound_lanes[0], out = t.minor_east.outbound_lanes[0];
  minor.route = {in, t.lane_connector.at({in, out}), out};
  minor.s0 = scene::polyline_length(map.lane(in)->baseline) - 60.0, minor.v0 = 8.0, minor.desired_speed = 8.0;
  w.vehicles.push_back(minor);
  w.duration_s = 30.0;
  const SimulatedWorld sim = simulate(map, w);
  const scene::Polygon& junction = map.data().intersections[1].polygon;
  double stopped = 0.0, entered_at = -1.0, ego_left_at = -1.0;
  for (size_t k = 0; k < sim.frames.size(); ++k) {
    const auto& f = sim.frames[k];
    const double t_s = static_cast<double>(k) * kLogDt;
    for (const auto& o : f.objects)
      if (o.track_token == minor.token) {
        if (o.speed() < 0.05 && entered_at < 0.0) stopped += kLogDt;
        if (entered_at < 0.0 && scene::contains(junction, o.center.point())) entered_at = t_s;
      }
    if (ego_left_at < 0.0 && f.ego.rear_axle.y - t.origin_utm.y > t.north_intersection_y + 15.0) ego_left_at = t_s;
  }
  EXPECT_GE(stopped, 1.5);  // a full stop, held
  ASSERT_GT(entered_at, 0.0);  // and then it goes
  ASSERT_GT(ego_left_at, 0.0);
  EXPECT_GT(entered_at, ego_left_at - 2.0);  // not before the priority car has (almost) passed
  EXPECT_EQ(check_expert(map, sim.frames).collisions, 0);
}

class GeneratedSuite : public ::testing::Test {
 protected:
  static inline fs::path dir_;
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("hoplan_suite_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    SuiteOptions o;
    o.per_type = 2;
    o.seed = 11;
    o.out_dir = dir_.string();
    o.threads = 2;
    generate_suite(o);
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
};

TEST_F(GeneratedSuite, TheReaderFindsEveryTypeAndEachTriggerHoldsAtItsTag) {
  const nuplan::Dataset d = nuplan::open_dataset(dir_.string());
  EXPECT_EQ(d.logs.size(), 28u);
  const auto refs = nuplan::find_scenarios(d, nuplan::ScenarioFilter::challenge());
  std::map<std::string, int> per_type;
  for (const auto& r : refs) per_type[r.type]++;
  EXPECT_EQ(per_type.size(), 14u);
  for (const auto& [t, n] : per_type) EXPECT_EQ(n, 2) << t;
  const scene::Map map(nuplan::read_map(d.maps_root, kTownLocation));
  for (const auto& r : refs) {
    const nuplan::LogReader log(r.db_path);
    // The 20 Hz log around the tag, read back from disk.
    const int begin = r.frame - 20, end = std::min(static_cast<int>(log.clock().size()), r.frame + 140);
    const auto frames = log.read_frames(begin, end, 1);
    EXPECT_TRUE(trigger_holds(r.type, map, frames, r.frame - begin)) << r.type << " in " << r.log_name;
    // The scenario as the simulator sees it: 151 iterations, history, route, goal.
    const scene::Scenario s = nuplan::load_scenario(log, r);
    EXPECT_EQ(s.frames.size(), 151u) << r.type;
    EXPECT_EQ(s.history.size(), 21u) << r.type;
    EXPECT_FALSE(s.route_roadblock_ids.empty());
    ASSERT_TRUE(s.mission_goal.has_value());
    for (scene::MapId id : s.route_roadblock_ids) EXPECT_TRUE(map.roadblock(id) || map.roadblock_connector(id)) << id;
  }
}

TEST_F(GeneratedSuite, TheExpertIsCollisionFreeOnRoadWithinLimitsAndComfortable) {
  const nuplan::Dataset d = nuplan::open_dataset(dir_.string());
  const scene::Map map(nuplan::read_map(d.maps_root, kTownLocation));
  for (const auto& r : nuplan::find_scenarios(d, nuplan::ScenarioFilter::challenge())) {
    const nuplan::LogReader log(r.db_path);
    const scene::Scenario s = nuplan::load_scenario(log, r);
    std::vector<scene::Frame> all = s.history;
    all.insert(all.end(), s.frames.begin(), s.frames.end());
    const ExpertReport rep = check_expert(map, all);
    EXPECT_EQ(rep.collisions, 0) << r.type << ": " << rep.summary();
    EXPECT_LE(rep.max_corner_outside, 0.0) << r.type << ": " << rep.summary();
    EXPECT_LE(rep.max_overspeed, 0.01) << r.type << ": " << rep.summary();
    EXPECT_TRUE(rep.comfortable()) << r.type << ": " << rep.summary();
    // The expert makes progress; those whose type is about waiting or crawling move on
    // by the end of the log (the light turns green, the pedestrian has crossed).
    const scene::Frame& last = s.future.empty() ? s.frames.back() : s.future.back();
    const double moved = scene::distance(s.frames.front().ego.rear_axle.point(), last.ego.rear_axle.point());
    static const std::set<std::string> waiting{"stationary_in_traffic", "stopping_with_lead", "waiting_for_pedestrian_to_cross",
                                               "low_magnitude_speed"};
    EXPECT_GT(moved, waiting.count(r.type) ? 1.0 : 30.0) << r.type;
  }
}

std::string bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

TEST_F(GeneratedSuite, TheSameSeedGivesByteIdenticalFiles) {
  const fs::path again = fs::temp_directory_path() / ("hoplan_suite_again_" + std::to_string(::getpid()));
  fs::remove_all(again);
  SuiteOptions o;
  o.per_type = 2;
  o.seed = 11;
  o.out_dir = again.string();
  o.threads = 1;  // a different schedule, the same bytes
  generate_suite(o);
  int files = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir_)) {
    if (!e.is_regular_file()) continue;
    const fs::path other = again / fs::relative(e.path(), dir_);
    ASSERT_TRUE(fs::exists(other)) << other;
    EXPECT_TRUE(bytes(e.path()) == bytes(other)) << fs::relative(e.path(), dir_);
    ++files;
  }
  EXPECT_EQ(files, 28 + 2);  // logs, map, version file
  fs::remove_all(again);
}

TEST(Suite, RefusesToOverwriteAndLeavesNothingHalfWritten) {
  const fs::path out = fs::temp_directory_path() / ("hoplan_suite_bad_" + std::to_string(::getpid()));
  fs::remove_all(out);
  SuiteOptions o;
  o.out_dir = out.string();
  o.types = {"starting_left_turn", "not_a_type"};
  EXPECT_THROW(generate_suite(o), std::invalid_argument);
  EXPECT_FALSE(fs::exists(out));
  fs::create_directories(out);
  o.types = {"starting_left_turn"};
  try {
    generate_suite(o);
    ADD_FAILURE() << "overwrote an existing directory";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("already exists"), std::string::npos);
  }
  for (const auto& e : fs::directory_iterator(fs::temp_directory_path()))
    EXPECT_EQ(e.path().filename().string().find(out.filename().string() + ".partial"), std::string::npos);
  fs::remove_all(out);
}

}  // namespace
}  // namespace hoplan::synth
