// The nuPlan reader against nuplan-mini, a dataset written independently of hoplan
// that nuplan-devkit loads: the scenarios it extracts, their timing, and the map in UTM.
#include <gtest/gtest.h>

#include <cmath>

#include "host/nuplan/map_io.h"
#include "host/nuplan/scenarios.h"

namespace hoplan::nuplan {
namespace {

const std::string kRoot = HOPLAN_FIXTURES "/nuplan-mini";
const std::string kLog = kRoot + "/data/2021.09.01.12.00.00_veh-99_00000_00700.db";

TEST(FixtureReader, ReadsTheLogTables) {
  LogReader log(kLog);
  EXPECT_EQ(log.info().map_version, "us-nv-las-vegas-strip");
  EXPECT_EQ(log.clock().size(), 700u);  // 35 s at 20 Hz
  EXPECT_EQ(log.scenes().size(), 14u);
  EXPECT_EQ(log.scenes()[0].name, "scene-0000");
  ASSERT_TRUE(log.scenes()[0].goal.has_value());
  EXPECT_EQ(log.scenes()[0].roadblock_ids, (std::vector<scene::MapId>{1001, 3001, 1002}));
  EXPECT_EQ(log.tags().size(), 5u);
  const scene::Frame f = log.read_frame(0);
  EXPECT_NEAR(f.ego.rear_axle.x, 664341.235265875, 1e-6);
  EXPECT_NEAR(f.ego.vx, 10.0, 1e-6);
  EXPECT_EQ(f.token.size(), 16u);
  EXPECT_FALSE(f.objects.empty());
  EXPECT_EQ(f.lights.size(), 8u);
}

TEST(FixtureReader, ExtractsTheDevkitsThreeScenarios) {
  const Dataset d = open_dataset(kRoot);
  const auto refs = find_scenarios(d, ScenarioFilter::challenge());
  ASSERT_EQ(refs.size(), 3u);
  // The tag at 1 s lies in the first scene (invalid); the others give one each.
  std::vector<std::string> types;
  for (const auto& r : refs) types.push_back(r.type);
  std::sort(types.begin(), types.end());
  EXPECT_EQ(types, (std::vector<std::string>{"following_lane_with_lead", "high_magnitude_speed",
                                             "starting_straight_traffic_light_intersection_traversal"}));
  LogReader log(kLog);
  for (const auto& r : refs) {
    const scene::Scenario s = load_scenario(log, r);
    EXPECT_EQ(s.frames.size(), 151u) << r.type;
    EXPECT_EQ(s.history.size(), 21u) << r.type;
    // Iteration 0 is 3 s before the tag; the tag is iteration 30.
    EXPECT_NEAR(static_cast<double>(r.timestamp_us - s.frames[0].timestamp_us) * 1e-6, 3.0, 0.03);
    EXPECT_EQ(s.frames[30].token, r.token);
    for (size_t i = 1; i < s.frames.size(); ++i)
      EXPECT_NEAR(static_cast<double>(s.frames[i].timestamp_us - s.frames[i - 1].timestamp_us) * 1e-6, 0.1, 0.01);
    EXPECT_NEAR(static_cast<double>(s.frames[0].timestamp_us - s.history.back().timestamp_us) * 1e-6, 0.1, 0.01);
    ASSERT_TRUE(s.mission_goal.has_value());
  }
}

TEST(FixtureReader, ReprojectsTheMapToUtmWhereTheLogDrives) {
  const scene::Map map(read_map(kRoot + "/maps", "us-nv-las-vegas-strip"));
  EXPECT_EQ(map.data().utm_epsg, 32611);
  EXPECT_EQ(map.data().lane_connectors.size(), 8u);
  EXPECT_EQ(map.data().stop_lines.size(), 4u);
  ASSERT_NE(map.lane(2001), nullptr);
  EXPECT_NEAR(*map.lane(2001)->speed_limit, 13.4112, 1e-9);
  // Ego poses of the log are in UTM: every one lies on the drivable area, most in a lane.
  LogReader log(kLog);
  int in_lane = 0, frames = 0;
  for (int i = 0; i < static_cast<int>(log.clock().size()); i += 20, ++frames) {
    const auto f = log.read_frame(i);
    const scene::Point p = f.ego.rear_axle.point();
    EXPECT_TRUE(map.in_drivable_area(p)) << "frame " << i;
    const auto near = map.nearest_lane(p);
    ASSERT_TRUE(near.has_value());
    EXPECT_LT(near->distance, 1.0) << "frame " << i;
    in_lane += map.lane_at(p) != nullptr || map.objects_at(p, scene::Layer::LaneConnector).size() > 0;
  }
  EXPECT_EQ(in_lane, frames);
  // The route's roadblocks exist.
  EXPECT_NE(map.roadblock(1001), nullptr);
  EXPECT_NE(map.roadblock_connector(3001), nullptr);
}

}  // namespace
}  // namespace hoplan::nuplan
