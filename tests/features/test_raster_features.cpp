// The 6-channel raster from a scene: closed-form pixel expectations per channel on a
// hand-built map, the traffic-light encoding, and CPU = GLSL bit for bit on a
// generated scenario.
#include <gtest/gtest.h>

#include "host/features/raster_features.h"
#include "host/scene/vehicle.h"
#include "host/synth/suite.h"
#include "tests/support/gl_fixture.h"

namespace hoplan::features {
namespace {

using scene::MapId;
using scene::Point;

// A straight 3.5 m lane along +x from x = -50 to 50 around (1000, 2000), a connector
// continuing it to x = 60, a crosswalk across it at x = 20 (4 m wide), a pick-up area
// along its right side from x = -30 to -20.
scene::MapData straight_map() {
  scene::MapData m;
  const Point o{1000.0, 2000.0};
  scene::Lane l;
  l.id = 11;
  l.roadblock_id = 21;
  l.baseline = {o + Point{-50, 0}, o + Point{50, 0}};
  l.polygon = {o + Point{-50, -1.75}, o + Point{50, -1.75}, o + Point{50, 1.75}, o + Point{-50, 1.75}};
  m.lanes.push_back(l);
  scene::Lane l2 = l;
  l2.id = 12, l2.roadblock_id = 22;
  l2.baseline = {o + Point{60, 0}, o + Point{100, 0}};
  l2.polygon = {o + Point{60, -1.75}, o + Point{100, -1.75}, o + Point{100, 1.75}, o + Point{60, 1.75}};
  m.lanes.push_back(l2);
  scene::LaneConnector c;
  c.id = 31, c.roadblock_connector_id = 41, c.from_lane = 11, c.to_lane = 12;
  c.baseline = {o + Point{50, 0}, o + Point{60, 0}};
  c.polygon = {o + Point{50, -1.75}, o + Point{60, -1.75}, o + Point{60, 1.75}, o + Point{50, 1.75}};
  c.stop_lines = {51};
  m.lane_connectors.push_back(c);
  m.roadblocks.push_back({21, l.polygon, {11}});
  m.roadblocks.push_back({22, l2.polygon, {12}});
  m.roadblock_connectors.push_back({41, c.polygon, 21, 22, std::nullopt, {31}});
  m.crosswalks.push_back({61, {o + Point{18, -3}, o + Point{22, -3}, o + Point{22, 3}, o + Point{18, 3}}});
  m.pudo.push_back({71, {o + Point{-30, -3.5}, o + Point{-20, -3.5}, o + Point{-20, -0.5}, o + Point{-30, -0.5}}});
  return m;
}

struct Raster {
  Tensor t;
  float at(int ch, Point ego_frame_point) const {
    int r = 0, c = 0;
    EXPECT_TRUE(kernels::kRasterGrid.pixel_of(ego_frame_point, r, c));
    return t.at(0, ch, r, c);
  }
  double sum(int ch) const {
    double s = 0.0;
    for (int r = 0; r < 224; ++r)
      for (int c = 0; c < 224; ++c) s += t.at(0, ch, r, c);
    return s;
  }
};

scene::Frame ego_at(double x, double y, double heading, double speed) {
  scene::Frame f;
  f.ego.rear_axle = {x, y, heading};
  f.ego.vx = speed;
  return f;
}

TEST(RasterFeatures, ChannelsFollowTheClosedForm) {
  const scene::Map map(straight_map());
  scene::Frame f = ego_at(1000.0, 2000.0, 0.0, 12.0);
  scene::TrackedObject car;
  car.track_token = "0000000000000001";
  car.center = {1010.0, 2000.0, 0.0};
  car.length = 4.0, car.width = 2.0;
  f.objects.push_back(car);
  scene::Frame past = f;
  past.objects[0].center.x = 1005.0;  // 0.5 s ago it was 5 m back
  f.lights.push_back({31, scene::LightStatus::Green});
  const std::vector<MapId> route{21, 41, 22};
  FeatureInput in{&f, {&past}, route};
  FeatureBuilder b{ops::ComputeDevice{}};
  Raster r;
  b.build(map, in, r.t);
  ASSERT_EQ(r.t.shape(), (Shape{1, 6, 224, 224}));
  // 0: the Pacifica box, 5.176 x 2.297 m at 0.5 m/px: 10 rows x 4 or 5 columns of centres.
  EXPECT_EQ(r.at(kChannelEgo, {1.5, 0.2}), 1.0f);
  EXPECT_EQ(r.at(kChannelEgo, {-1.5, 0.2}), 0.0f);
  EXPECT_NEAR(r.sum(kChannelEgo), 10 * 4, 10.0 + 1e-9);
  // 1: the car now 1.0, its place 0.5 s ago 0.8, nothing behind that.
  EXPECT_EQ(r.at(kChannelAgents, {10.0, 0.0}), 1.0f);
  EXPECT_EQ(r.at(kChannelAgents, {4.1, 0.0}), 0.8f);
  EXPECT_EQ(r.at(kChannelAgents, {-5.0, 0.0}), 0.0f);
  // 2: lane 0.5, crosswalk 1.0 (on top under max), off-road 0.
  EXPECT_EQ(r.at(kChannelRoad, {5.0, 1.0}), 0.5f);
  EXPECT_EQ(r.at(kChannelRoad, {20.0, 1.0}), 1.0f);
  EXPECT_EQ(r.at(kChannelRoad, {20.0, 2.5}), 1.0f);  // crosswalk beyond the lane
  EXPECT_EQ(r.at(kChannelRoad, {5.0, 5.0}), 0.0f);
  // A pick-up area over the lane's kerb side: 0.75, on the lane and beyond it.
  EXPECT_EQ(r.at(kChannelRoad, {-25.0, -1.0}), 0.75f);
  EXPECT_EQ(r.at(kChannelRoad, {-25.0, -3.0}), 0.75f);
  EXPECT_EQ(r.at(kChannelRoad, {-25.0, 1.0}), 0.5f);
  // 3: the baseline, one pixel wide, green connector 1.0.
  EXPECT_EQ(r.at(kChannelBaselines, {30.1, 0.1}), 1.0f);
  EXPECT_EQ(r.at(kChannelBaselines, {30.1, 1.1}), 0.0f);
  EXPECT_EQ(r.at(kChannelBaselines, {55.1, 0.1}), 1.0f);
  // 4: the route through the green connector.
  EXPECT_EQ(r.at(kChannelRoute, {55.0, 1.0}), 1.0f);
  EXPECT_EQ(r.at(kChannelRoute, {5.0, 1.0}), 1.0f);
  EXPECT_EQ(r.at(kChannelRoute, {5.0, 3.0}), 0.0f);
  // 5: the speed plane, 12 / 30 everywhere.
  EXPECT_EQ(r.at(kChannelSpeed, {-50.0, 40.0}), 0.4f);
  EXPECT_NEAR(r.sum(kChannelSpeed), 0.4 * 224 * 224, 1e-2);

  // A red light: the connector leaves the route and its baseline dims to 0.5.
  f.lights[0].status = scene::LightStatus::Red;
  b.build(map, in, r.t);
  EXPECT_EQ(r.at(kChannelRoute, {55.0, 1.0}), 0.0f);
  EXPECT_EQ(r.at(kChannelRoute, {5.0, 1.0}), 1.0f);  // the roadblock before it stays
  EXPECT_EQ(r.at(kChannelBaselines, {55.1, 0.1}), 0.5f);
}

TEST(RasterFeatures, TheEgoFrameRotatesWithTheHeading) {
  const scene::Map map(straight_map());
  // Heading +90 degrees: the lane (along +x) now runs across the grid, to the ego's right.
  scene::Frame f = ego_at(1000.0, 2000.0, 0.5 * std::numbers::pi, 0.0);
  FeatureBuilder b{ops::ComputeDevice{}};
  Raster r;
  b.build(map, {&f, {}, {}}, r.t);
  EXPECT_EQ(r.at(kChannelRoad, {0.5, -30.0}), 0.5f);  // world +x = ego right (-y)
  EXPECT_EQ(r.at(kChannelRoad, {30.0, 0.5}), 0.0f);
  EXPECT_EQ(r.sum(kChannelSpeed), 0.0);
}

TEST(RasterFeatures, BadInputIsRejected) {
  const scene::Map map(straight_map());
  scene::Frame f = ego_at(NAN, 2000.0, 0.0, 1.0);
  FeatureBuilder b{ops::ComputeDevice{}};
  Tensor t;
  EXPECT_THROW(b.build(map, {&f, {}, {}}, t), std::invalid_argument);
  EXPECT_THROW(b.build(map, {nullptr, {}, {}}, t), std::invalid_argument);
}

// A scene built again into a recycled RasterScene (its point lists reused) holds exactly
// what a fresh scene gets, step after step (the planner's allocation test checks that the
// reuse allocates nothing).
TEST(RasterFeatures, ARecycledSceneEqualsAFreshOne) {
  const synth::Town town = synth::make_town(2);
  const scene::Map map(town.map);
  const synth::GeneratedLog g = synth::generate_log(town, map, "starting_left_turn", 0, 2);
  const auto& frames = g.content.frames;
  const int k0 = g.content.tags[0].frame;
  kernels::RasterScene reused;
  SceneScratch scratch;
  for (int k : {k0 - 20, k0 - 19, k0 - 18, k0}) {
    std::vector<const scene::Frame*> past;
    for (int j = 1; j <= 4; ++j) past.push_back(&frames[static_cast<size_t>(k - 10 * j)]);
    const FeatureInput in{&frames[static_cast<size_t>(k)], past, g.content.scenes[0].roadblock_ids};
    kernels::RasterScene fresh;
    build_raster_scene(map, in, kernels::kRasterGrid, fresh);
    build_raster_scene(map, in, kernels::kRasterGrid, reused, &scratch);
    ASSERT_EQ(reused.polygons.size(), fresh.polygons.size()) << k;
    ASSERT_EQ(reused.polylines.size(), fresh.polylines.size()) << k;
    ASSERT_EQ(reused.boxes.size(), fresh.boxes.size()) << k;
    ASSERT_GT(fresh.polygons.size(), 3u);
    for (size_t i = 0; i < fresh.polygons.size(); ++i) {
      const auto &a = fresh.polygons[i], &b = reused.polygons[i];
      ASSERT_EQ(a.points.size(), b.points.size());
      for (size_t j = 0; j < a.points.size(); ++j) EXPECT_TRUE(a.points[j].x == b.points[j].x && a.points[j].y == b.points[j].y);
      EXPECT_EQ(a.channel, b.channel);
      EXPECT_EQ(a.value, b.value);
    }
    for (size_t i = 0; i < fresh.polylines.size(); ++i) {
      ASSERT_EQ(fresh.polylines[i].points.size(), reused.polylines[i].points.size());
      for (size_t j = 0; j < fresh.polylines[i].points.size(); ++j)
        EXPECT_TRUE(fresh.polylines[i].points[j].x == reused.polylines[i].points[j].x &&
                    fresh.polylines[i].points[j].y == reused.polylines[i].points[j].y);
    }
  }
  // The clip's two intermediate lists (the moved points and the pass buffer) went back to
  // the spares after the last primitive.
  EXPECT_EQ(reused.spare_points.size(), 2u);
}

TEST(RasterFeaturesEquivalence, CpuAndGlslAgreeBitForBitOnAGeneratedScenario) {
  HOPLAN_REQUIRE_GL(rt);
  const synth::Town town = synth::make_town(2);
  const scene::Map map(town.map);
  FeatureBuilder cpu{ops::ComputeDevice{}}, gpu{testing::shared_gl_device()};
  for (const char* type : {"starting_left_turn", "stationary_in_traffic", "waiting_for_pedestrian_to_cross"}) {
    const synth::GeneratedLog g = synth::generate_log(town, map, type, 0, 2);
    const auto& frames = g.content.frames;
    for (int k : {g.content.tags[0].frame - 60, g.content.tags[0].frame}) {
      std::vector<const scene::Frame*> past;
      for (int j = 1; j <= 4; ++j) past.push_back(&frames[static_cast<size_t>(k - 10 * j)]);
      const FeatureInput in{&frames[static_cast<size_t>(k)], past, g.content.scenes[0].roadblock_ids};
      Tensor a, b;
      cpu.build(map, in, a);
      gpu.build(map, in, b);
      ASSERT_EQ(a.shape(), b.shape());
      size_t diff = 0;
      for (size_t i = 0; i < a.size(); ++i) diff += a.data()[i] != b.data()[i];
      EXPECT_EQ(diff, 0u) << type << " frame " << k;
    }
  }
}

}  // namespace
}  // namespace hoplan::features
