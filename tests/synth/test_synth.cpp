// The synthetic world: the town's geometry, closed-form motion, and a generated suite
// read back through the nuPlan reader: every type's trigger at its tag, a clean expert,
// byte-identical files for the same seed, and no partial output on failure.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <functional>
#include <map>
#include <memory>
#include <numbers>
#include <set>

#include <nlohmann/json.hpp>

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

// Every junction of a procedural town has its lanes joined: connectors start where their
// lane ends and end where the next begins, every inbound lane has a way on, roadblock
// connectors name the roadblocks of their lanes, and everything drivable lies on the
// drivable area.
TEST(Town, EveryConnectorJoinsItsLanesAndEveryLaneHasAWayOn) {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const Town t = make_town(seed);
    const scene::Map map(t.map);
    for (const auto& c : t.map.lane_connectors) {
      const scene::Lane* from = map.lane(c.from_lane);
      const scene::Lane* to = map.lane(c.to_lane);
      ASSERT_TRUE(from && to);
      EXPECT_LT(scene::distance(from->baseline.back(), c.baseline.front()), 1e-6);
      EXPECT_LT(scene::distance(to->baseline.front(), c.baseline.back()), 1e-6);
      const auto* rbc = map.roadblock_connector(c.roadblock_connector_id);
      ASSERT_NE(rbc, nullptr);
      EXPECT_EQ(rbc->from_roadblock, from->roadblock_id);
      EXPECT_EQ(rbc->to_roadblock, to->roadblock_id);
      ASSERT_TRUE(t.connectors.count(c.id));
      EXPECT_EQ(c.has_traffic_light(), t.junctions[static_cast<size_t>(t.connectors.at(c.id).junction)].control == Control::Signal);
      for (size_t k = 0; k < c.baseline.size(); k += 4) EXPECT_TRUE(map.in_drivable_area(c.baseline[k])) << "seed " << seed << " connector " << c.id;
    }
    for (const auto& r : t.roads) {
      for (const MapId id : r.lanes_fwd_ids) {
        EXPECT_TRUE(r.junction_end < 0 || !map.lane(id)->outgoing.empty()) << "seed " << seed << " lane " << id;
      }
      for (const MapId id : r.lanes_bwd_ids) {
        EXPECT_TRUE(r.junction_start < 0 || !map.lane(id)->outgoing.empty()) << "seed " << seed << " lane " << id;
      }
    }
    for (const auto& l : t.map.lanes)
      for (size_t k = 0; k < l.baseline.size(); ++k)  // (ends at the town's edge lie on the road's end)
        EXPECT_LT(map.distance_to_drivable_area(l.baseline[k]), 1e-6) << "seed " << seed << " lane " << l.id;
    // Lanes are lane_width wide: half a lane right of lane 0's baseline lies in lane 1.
    for (const auto& rb : t.map.roadblocks) {
      if (rb.lanes.size() < 2) continue;
      const scene::Lane* l0 = map.lane(rb.lanes[0]);
      const scene::Pose p = scene::pose_at(l0->baseline, 0.5 * scene::polyline_length(l0->baseline));
      const scene::Lane* right = map.lane_at(scene::to_global(p, {0.0, -t.lane_width}));
      ASSERT_NE(right, nullptr);
      EXPECT_EQ(right->id, rb.lanes[1]);
      break;
    }
  }
}

// What issue 17 asks of a town: >= 1 km^2, tens of junctions of every kind, T and 4-way,
// 1-3 lanes a direction and one-way roads, kerbside parking and pick-up areas.
TEST(Town, TownsAreLargeVariedAndDeterministic) {
  std::set<Control> controls;
  std::set<int> lanes_per_direction;
  int one_way = 0, t_junctions = 0, four_way = 0;
  for (std::uint64_t seed : {1u, 2u, 3u, 4u}) {
    const Town t = make_town(seed);
    EXPECT_GE(t.extent_km2, 1.0) << seed;
    EXPECT_GE(t.junctions.size(), 20u) << seed;
    EXPECT_FALSE(t.parking.empty());
    EXPECT_FALSE(t.map.pudo.empty());
    for (const auto& j : t.junctions) {
      controls.insert(j.control);
      t_junctions += j.roads.size() == 3;
      four_way += j.roads.size() >= 4;
      EXPECT_GE(j.roads.size(), 3u);
    }
    for (const auto& r : t.roads) {
      lanes_per_direction.insert(r.lanes_fwd);
      if (r.lanes_bwd) lanes_per_direction.insert(r.lanes_bwd);
      one_way += r.lanes_bwd == 0;
    }
  }
  EXPECT_EQ(controls.size(), 4u);
  EXPECT_EQ(lanes_per_direction, (std::set<int>{1, 2, 3}));
  EXPECT_GT(one_way, 0);
  EXPECT_GT(t_junctions, 0);
  EXPECT_GT(four_way, 0);
  // The same seed, the same town; another seed, another layout.
  const Town a = make_town(7), b = make_town(7), c = make_town(8);
  ASSERT_EQ(a.map.lanes.size(), b.map.lanes.size());
  ASSERT_EQ(a.map.lane_connectors.size(), b.map.lane_connectors.size());
  auto same = [](const scene::Polyline& x, const scene::Polyline& y) {
    return x.size() == y.size() && std::equal(x.begin(), x.end(), y.begin(), [](scene::Point p, scene::Point q) { return p.x == q.x && p.y == q.y; });
  };
  for (size_t i = 0; i < a.map.lanes.size(); ++i) EXPECT_TRUE(same(a.map.lanes[i].baseline, b.map.lanes[i].baseline)) << i;
  for (size_t i = 0; i < a.map.lane_connectors.size(); ++i) EXPECT_TRUE(same(a.map.lane_connectors[i].baseline, b.map.lane_connectors[i].baseline)) << i;
  EXPECT_EQ(a.map.location, "hoplan-synth-town-7");
  EXPECT_NE(a.map.lanes.front().baseline.front().x, c.map.lanes.front().baseline.front().x);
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

struct TestTown {
  Town town = make_town(5);
  scene::Map map{town.map};
  // A connector of the given kind whose inbound lane is long enough to come up to it.
  MapId connector(const std::function<bool(const scene::LaneConnector&, const ConnectorInfo&)>& f, double min_lane = 100.0) const {
    for (const auto& c : town.map.lane_connectors)
      if (f(c, town.connectors.at(c.id)) && scene::polyline_length(map.lane(c.from_lane)->baseline) >= min_lane) return c.id;
    return 0;
  }
  // A straight signalised connector whose inbound lane is long enough to come up to it.
  MapId straight_signalised() const {
    return connector([](const scene::LaneConnector& lc, const ConnectorInfo& i) { return lc.has_traffic_light() && i.turn == Turn::Straight; });
  }
  double length(MapId lane) const { return scene::polyline_length(*map.baseline(lane)); }
  // The last roadblock of two lanes or more whose first lane is longer than `min_length` (nullptr if none).
  const scene::Roadblock* multi_lane_roadblock(double min_length) const {
    const scene::Roadblock* rb = nullptr;
    for (const auto& r : town.map.roadblocks)
      if (r.lanes.size() >= 2 && length(r.lanes[0]) > min_length) rb = &r;
    return rb;
  }
  // The last lane of the town longer than `min_length` (nullptr if none).
  const scene::Lane* lane_longer_than(double min_length) const {
    const scene::Lane* lane = nullptr;
    for (const auto& l : town.map.lanes)
      if (length(l.id) > min_length) lane = &l;
    return lane;
  }
};

TEST(World, ACarAtConstantSpeedCoversSpeedTimesTime) {
  const TestTown w;
  const scene::Lane* long_lane = w.lane_longer_than(150.0);
  ASSERT_NE(long_lane, nullptr);
  const MapId lane = long_lane->id;
  WorldSpec spec;
  spec.vehicles.push_back(ego_on({lane}, 20.0, 5.0, 5.0));  // at the limit of its own wish: IDM's a = 0
  spec.duration_s = 2.05;
  const SimulatedWorld out = simulate(w.town, w.map, spec);
  ASSERT_EQ(out.frames.size(), 41u);
  const scene::Path path(w.map, {lane});
  const double s0 = path.project_near(out.frames[0].ego.rear_axle.point(), 20.0, 5.0, 5.0).arc;
  const double s1 = path.project_near(out.frames[40].ego.rear_axle.point(), 30.0, 5.0, 5.0).arc;
  EXPECT_NEAR(s1 - s0, 10.0, 1e-6);  // 5 m/s for 2 s
  EXPECT_EQ(out.frames[40].timestamp_us, 2'000'000);
}

TEST(World, ACarStopsAtARedLightBehindTheStopLineAndDecidesOnYellow) {
  const TestTown w;
  const MapId c = w.straight_signalised();
  ASSERT_NE(c, 0);
  const scene::LaneConnector& lc = *w.map.lane_connector(c);
  const double len = w.length(lc.from_lane);
  const std::vector<MapId> route{lc.from_lane, c, lc.to_lane};
  {
    WorldSpec spec;
    spec.vehicles.push_back(ego_on(route, len - 80.0, 8.0, 8.0));
    spec.duration_s = 25.0;  // no plan: every signalised connector is red
    const SimulatedWorld out = simulate(w.town, w.map, spec);
    const scene::Frame& last = out.frames.back();
    EXPECT_LT(last.ego.speed(), 1e-9);
    // The front bumper waits 4.5 m (+0.3 margin) before the connector, behind the stop line 3-4 m before it.
    const scene::Point front = scene::front_of(last.ego.rear_axle);
    const double to_end = len - scene::project(w.map.lane(lc.from_lane)->baseline, front).arc;
    EXPECT_GT(to_end, 4.0);
    EXPECT_LT(to_end, 5.5);
    EXPECT_TRUE(check_expert(w.map, out.frames).comfortable()) << check_expert(w.map, out.frames).summary();
    EXPECT_EQ(light_at(spec, c, 3.0), scene::LightStatus::Red);
  }
  // Green until 1 s, then yellow: 30 m out at 8 m/s it stops (needs 1.2 m/s^2); 8 m out it goes on.
  for (const double out_m : {30.0, 8.0}) {
    WorldSpec spec;
    spec.lights[c] = {{0.0, 1.0, scene::LightStatus::Green}, {1.0, 4.0, scene::LightStatus::Yellow}};
    spec.vehicles.push_back(ego_on(route, len - out_m - scene::kPacifica.front_length - 8.0, 8.0, 8.0));
    spec.duration_s = 12.0;
    EXPECT_EQ(light_at(spec, c, 2.0), scene::LightStatus::Yellow);
    EXPECT_EQ(light_at(spec, c, 5.0), scene::LightStatus::Red);
    const SimulatedWorld out = simulate(w.town, w.map, spec);
    if (out_m > 20.0) {
      EXPECT_EQ(out.expert.yellow_stops, 1);
      EXPECT_LT(out.frames.back().ego.speed(), 1e-9);
    } else {
      EXPECT_EQ(out.expert.yellow_goes, 1);
      EXPECT_GT(out.frames.back().ego.speed(), 5.0);
    }
  }
}

TEST(World, AtAStopSignACarStopsWaitsThenGoes) {
  const TestTown w;
  const MapId c = w.connector([&](const scene::LaneConnector& lc, const ConnectorInfo& i) {
    const Control k = w.town.junctions[static_cast<size_t>(i.junction)].control;
    return (k == Control::AllWayStop || k == Control::MinorStop) && i.rank < 2 && !lc.has_traffic_light() && i.turn == Turn::Straight;
  }, 60.0);
  ASSERT_NE(c, 0);
  const scene::LaneConnector& lc = *w.map.lane_connector(c);
  WorldSpec spec;
  spec.vehicles.push_back(ego_on({lc.from_lane, c, lc.to_lane}, w.length(lc.from_lane) - 50.0, 7.0, 7.0));
  spec.duration_s = 20.0;
  const SimulatedWorld out = simulate(w.town, w.map, spec);
  double stopped = 0.0;
  for (const auto& f : out.frames) stopped += f.ego.speed() < 0.05 ? kLogDt : 0.0;
  EXPECT_GE(stopped, 1.0);  // a full stop, held
  EXPECT_EQ(out.expert.stop_signs, 1);
  EXPECT_GT(out.frames.back().ego.speed(), 3.0);  // and then it goes
  EXPECT_TRUE(check_expert(w.map, out.frames).clean()) << check_expert(w.map, out.frames).summary();
}

TEST(World, ALaneChangeWaitsForAGapInTheTargetLane) {
  const TestTown w;
  const scene::Roadblock* rb = w.multi_lane_roadblock(180.0);
  ASSERT_NE(rb, nullptr);
  WorldSpec spec;
  auto ego = ego_on({rb->lanes[0], rb->lanes[1]}, 5.0, 6.0, 6.0);
  spec.vehicles.push_back(ego);
  // A faster car in the target lane beside the ego: the change waits until it has passed.
  VehicleSpec other;
  other.token = "00000000000000a1";
  other.route = {rb->lanes[1]};
  other.s0 = 10.0, other.v0 = 8.0, other.desired_speed = 9.0;
  spec.vehicles.push_back(other);
  spec.duration_s = 15.0;
  const SimulatedWorld out = simulate(w.town, w.map, spec);
  EXPECT_EQ(out.expert.lane_changes, 1);
  EXPECT_GT(out.expert.lane_change_waits, 0);
  const scene::Lane* end_lane = w.map.lane_at(out.frames.back().ego.rear_axle.point());
  ASSERT_NE(end_lane, nullptr);
  EXPECT_EQ(end_lane->id, rb->lanes[1]);
  EXPECT_EQ(check_expert(w.map, out.frames).collisions, 0);
}

// An overtake: the expert's route passes a slow car on the left, and it makes the change
// only once it has come up behind it (within 25 m + 2.5 s of it), not where the route
// allows it first; then it drives by.
TEST(World, TheExpertOvertakesASlowCarOnceItHasComeUpBehindIt) {
  const TestTown w;
  const scene::Roadblock* rb = w.multi_lane_roadblock(250.0);
  ASSERT_NE(rb, nullptr);
  const MapId kerb = rb->lanes.back(), left = rb->lanes[rb->lanes.size() - 2];
  WorldSpec spec;
  auto ego = ego_on({kerb, left}, 5.0, 9.0, 9.0);
  ego.lane_change_passes = true;
  spec.vehicles.push_back(ego);
  VehicleSpec slow;
  slow.token = "00000000000000a2";
  slow.route = {kerb};
  slow.s0 = 110.0, slow.v0 = 3.5, slow.desired_speed = 3.5;
  spec.vehicles.push_back(slow);
  spec.duration_s = 24.0;
  const SimulatedWorld out = simulate(w.town, w.map, spec);
  EXPECT_EQ(out.expert.lane_changes, 1);
  EXPECT_EQ(out.expert.overtakes, 1);
  // Where the change began: the first frame whose rear axle has left the kerb lane's middle by 0.3 m.
  const scene::Path kerb_path(w.map, {kerb});
  int k_change = -1;
  for (size_t k = 0; k < out.frames.size() && k_change < 0; ++k)
    if (kerb_path.project_near(out.frames[k].ego.rear_axle.point(), 0.0, 0.0, kerb_path.length()).lateral > 0.3) k_change = static_cast<int>(k);
  ASSERT_GT(k_change, 0);
  const scene::Frame& f = out.frames[static_cast<size_t>(k_change)];
  const double ego_front = kerb_path.project_near(scene::front_of(f.ego.rear_axle), 0.0, 0.0, kerb_path.length()).arc;
  ASSERT_FALSE(f.objects.empty());
  const double slow_rear = kerb_path.project_near(f.objects.front().center.point(), 0.0, 0.0, kerb_path.length()).arc - 0.5 * f.objects.front().length;
  EXPECT_GT(k_change * kLogDt, 3.0);  // not at once: the slow car was 100 m ahead
  EXPECT_LT(slow_rear - ego_front, 25.0 + 2.5 * f.ego.speed() + 2.0);
  // And it went by.
  const scene::Frame& last = out.frames.back();
  const double ego_end = kerb_path.project_near(last.ego.rear_axle.point(), 0.0, 0.0, kerb_path.length()).arc;
  const double slow_end = kerb_path.project_near(last.objects.front().center.point(), 0.0, 0.0, kerb_path.length()).arc;
  EXPECT_GT(ego_end, slow_end + 5.0);
  EXPECT_EQ(check_expert(w.map, out.frames).collisions, 0);
}

TEST(World, TheExpertSteersAroundACarStickingIntoItsLane) {
  const TestTown w;
  const scene::Lane* lane = nullptr;
  for (const auto& l : w.town.map.lanes) {
    const auto* rb = w.map.roadblock(l.roadblock_id);
    if (rb->lanes.size() == 1 && w.length(l.id) > 150.0) lane = &l;
  }
  ASSERT_NE(lane, nullptr);
  WorldSpec spec;
  spec.vehicles.push_back(ego_on({lane->id}, 10.0, 6.0, 7.0));
  // Double-parked: midway between what blocks a car in the lane's middle and what the expert can pass.
  const double into = 0.5 * (least_blocking_protrusion(w.town.lane_width) + most_passable_protrusion(w.town.lane_width));
  ASSERT_GT(most_passable_protrusion(w.town.lane_width), least_blocking_protrusion(w.town.lane_width) + 0.1);
  const scene::Pose p = scene::pose_at(lane->baseline, 70.0);
  const scene::Point q = scene::to_global(p, {0.0, -0.5 * w.town.lane_width - 0.95 + into});
  spec.statics.push_back({"00000000000000b1", scene::ObjectType::Vehicle, {q.x, q.y, p.heading}, 4.6, 1.9, 1.5});
  spec.duration_s = 20.0;
  const SimulatedWorld out = simulate(w.town, w.map, spec);
  EXPECT_EQ(out.expert.nudges, 1);
  const ExpertReport r = check_expert(w.map, out.frames);
  EXPECT_EQ(r.collisions, 0) << r.summary();
  EXPECT_LE(r.max_corner_outside, 0.0) << r.summary();
  EXPECT_TRUE(r.comfortable()) << r.summary();  // the nudge's lateral jerk limit keeps the yaw acceleration in bounds
  // Its centre stays kExpertCentreInside inside its own lane, and clear of the car by kExpertPassClearance.
  for (const auto& f : out.frames) {
    const scene::Pose c = scene::center_pose(f.ego.rear_axle);
    // (+0.1: the nudge holds the rear axle there; the centre, 1.4 m ahead of it, swings out while the car steers.)
    EXPECT_LE(std::abs(scene::project(lane->baseline, c.point()).lateral), 0.5 * w.town.lane_width - kExpertCentreInside + 0.1);
    EXPECT_GE(scene::convex_distance(scene::footprint(f.ego.rear_axle), f.objects.front().corners()), kExpertPassClearance - 0.1);
  }
  // Past it, and moving.
  const double arc = scene::project(lane->baseline, out.frames.back().ego.rear_axle.point()).arc;
  EXPECT_GT(arc, 80.0);
}

// Through a right turn the expert leans in: a rear axle on the connector's centre line
// would put the body's middle k f^2 / 4 outside it (0.5 m in this turn), towards the
// oncoming lane; the expert's rear axle runs inside by that much, read ahead of the car.
TEST(World, TheExpertLeansIntoATurn) {
  const TestTown w;
  const MapId c = w.connector([](const scene::LaneConnector&, const ConnectorInfo& i) { return i.turn == Turn::Right; }, 60.0);
  ASSERT_NE(c, 0);
  const scene::LaneConnector& lc = *w.map.lane_connector(c);
  WorldSpec spec;
  spec.vehicles.push_back(ego_on({lc.from_lane, c, lc.to_lane}, w.length(lc.from_lane) - 40.0, 5.0, 8.0));
  spec.lights[c] = {{0.0, 60.0, scene::LightStatus::Green}};  // where the junction has lights
  spec.duration_s = 25.0;
  const SimulatedWorld out = simulate(w.town, w.map, spec);
  const scene::Path path(w.map, {lc.from_lane, c, lc.to_lane});
  const double f2 = 0.25 * scene::kPacifica.front_length * scene::kPacifica.front_length;
  double worst_axle_rule = 0.0, worst_mid = 0.0, hint = 0.0;
  int in_turn = 0;
  for (const auto& f : out.frames) {
    const auto box = scene::footprint(f.ego.rear_axle);
    const auto centre = path.project_near(scene::center_of(f.ego.rear_axle), hint, 10.0, 20.0);
    hint = centre.arc;
    const double k = std::abs(path.curvature(centre.arc));
    if (k * f2 < 0.15) continue;  // not in the turn
    ++in_turn;
    // The body's lateral span about the path, its edges sampled every 0.1 m.
    double lo = INFINITY, hi = -INFINITY;
    for (size_t e = 0; e < 4; ++e)
      for (double u = 0.0; u <= 1.0; u += 0.02) {
        const scene::Point q = box[e] + u * (box[(e + 1) % 4] - box[e]);
        const double lat = path.project_near(q, centre.arc, 8.0, 8.0).lateral;
        lo = std::min(lo, lat), hi = std::max(hi, lat);
      }
    worst_mid = std::max(worst_mid, std::abs(0.5 * (lo + hi)));
    worst_axle_rule = std::max(worst_axle_rule, k * f2);
  }
  EXPECT_GT(in_turn, 20);
  EXPECT_GT(worst_axle_rule, 0.5);  // the rear axle on the centre line would put the body's middle this far out
  EXPECT_LT(worst_mid, 0.4);        // measured 0.34 (where the turn ends: the lean reads ahead), 0.53 without it
  EXPECT_TRUE(check_expert(w.map, out.frames).clean()) << check_expert(w.map, out.frames).summary();
}

// A pedestrian whose walk runs through a car standing in its way waits beside it and
// crosses once the car has gone; it never walks into it.
TEST(World, APedestrianWaitsForACarStandingInItsWay) {
  const TestTown w;
  const scene::Lane* lane = w.lane_longer_than(150.0);
  ASSERT_NE(lane, nullptr);
  WorldSpec spec;
  VehicleSpec ego = ego_on({lane->id}, 40.0, 0.0, 6.0);
  ego.stop_at = 40.0 + scene::kPacifica.front_length, ego.stop_until_t = 8.0;  // held where it stands until 8 s
  spec.vehicles.push_back(ego);
  // Across the lane through the middle of the car, 1.4 m/s from 1 s.
  const scene::Pose mid = scene::center_pose(scene::pose_at(lane->baseline, 40.0));
  const scene::Point a = scene::to_global(mid, {0.0, 6.0}), b = scene::to_global(mid, {0.0, -6.0});
  spec.pedestrians.push_back({"00000000000000c1", {1.0, 1.0 + 12.0 / 1.4}, {a, b}, std::nullopt});
  spec.duration_s = 20.0;
  const SimulatedWorld out = simulate(w.town, w.map, spec);
  EXPECT_EQ(check_expert(w.map, out.frames).collisions, 0);
  const auto ped = [](const scene::Frame& f) { return f.objects.front().center.point(); };
  // Unscripted it would be across by 9.6 s; it waited, so it is still short of the far kerb then...
  EXPECT_GT(scene::distance(ped(out.frames[static_cast<size_t>(9.6 / kLogDt)]), b), 1.0);
  // ...and gets there once the car has moved on.
  EXPECT_LT(scene::distance(ped(out.frames.back()), b), 1e-6);
}

// Someone who steps out as the car comes up: the walk's clock starts only once the ego
// is within the given distance of its first point.
TEST(World, APedestrianCanWaitForTheEgoToComeUp) {
  const TestTown w;
  const scene::Lane* lane = w.lane_longer_than(150.0);
  ASSERT_NE(lane, nullptr);
  WorldSpec spec;
  spec.vehicles.push_back(ego_on({lane->id}, 10.0, 5.0, 5.0));
  // 8 m to the ego's right, 80 m on; starts when the ego is within 30 m of it.
  const scene::Pose at = scene::pose_at(lane->baseline, 90.0);
  const scene::Point a = scene::to_global(at, {0.0, -8.0}), b = scene::to_global(at, {0.0, -12.0});
  spec.pedestrians.push_back({"00000000000000c2", {0.0, 2.0}, {a, b}, 30.0});
  spec.duration_s = 20.0;
  const SimulatedWorld out = simulate(w.town, w.map, spec);
  int first_move = -1;
  for (size_t k = 0; k < out.frames.size() && first_move < 0; ++k)
    if (scene::distance(out.frames[k].objects.front().center.point(), a) > 1e-9) first_move = static_cast<int>(k);
  ASSERT_GT(first_move, 0);
  // At 5 m/s from 80 m away the ego is within 30 m after about 10 s (50 m), not before.
  const scene::Frame& f = out.frames[static_cast<size_t>(first_move)];
  EXPECT_LT(scene::distance(f.ego.rear_axle.point(), a), 30.0 + 0.3);
  EXPECT_GT(scene::distance(out.frames[static_cast<size_t>(first_move - 2)].ego.rear_axle.point(), a), 30.0);
  EXPECT_GT(first_move * kLogDt, 9.0);
}

// Start speeds planned car by car are made to fit: a car planned at 14 m/s 20 m behind
// a standing one starts slow enough to stop behind it.
TEST(World, NobodyStartsFasterThanItCanStopBehindItsLeader) {
  const TestTown w;
  const scene::Lane* lane = w.lane_longer_than(200.0);
  ASSERT_NE(lane, nullptr);
  WorldSpec spec;
  spec.vehicles.push_back(ego_on({lane->id}, 60.0, 0.0, 0.1));  // behind both, within sensor range of them
  VehicleSpec lead, follower;
  lead.token = "00000000000000d1", follower.token = "00000000000000d2";
  lead.route = follower.route = {lane->id};
  lead.s0 = 120.0, lead.v0 = 0.0, lead.desired_speed = 0.1, lead.stop_at = 122.4;
  follower.s0 = 95.0, follower.v0 = 14.0, follower.desired_speed = 14.0;
  spec.vehicles.push_back(lead);
  spec.vehicles.push_back(follower);
  spec.duration_s = 10.0;
  const SimulatedWorld out = simulate(w.town, w.map, spec);
  EXPECT_EQ(out.agent_contacts, 0);
  const double gap = 120.0 - 95.0 - 0.5 * (lead.length + follower.length);
  const double v_first = out.frames.front().objects[1].speed();
  EXPECT_LE(v_first, std::sqrt(2.0 * 2.5 * (gap - follower.style.min_gap)) + 1e-9);
  EXPECT_GT(v_first, 5.0);
}

// An agent placed inside a junction against a red light is not there at all; one placed
// 20 m short of the red light at 14 m/s starts slow enough to stop before it, and does.
TEST(World, NobodyStartsInsideAJunctionOnRedOrTooFastToStopForIt) {
  const TestTown w;
  const MapId c = w.straight_signalised();
  ASSERT_NE(c, 0);
  const scene::LaneConnector& lc = *w.map.lane_connector(c);
  const double len = w.length(lc.from_lane);
  const std::vector<MapId> route{lc.from_lane, c, lc.to_lane};
  WorldSpec spec;  // no signal plan: every signalised connector is red
  spec.vehicles.push_back(ego_on(route, len - 90.0, 0.0, 0.1));
  VehicleSpec inside, coming;
  inside.token = "00000000000000f1", coming.token = "00000000000000f2";
  inside.route = coming.route = route;
  inside.s0 = len + 0.5 * w.length(c), inside.v0 = 6.0, inside.desired_speed = 6.0;
  coming.s0 = len - 20.0 - 0.5 * coming.length, coming.v0 = 14.0, coming.desired_speed = 14.0;  // front bumper 20 m out
  spec.vehicles.push_back(inside);
  spec.vehicles.push_back(coming);
  spec.duration_s = 15.0;
  const SimulatedWorld out = simulate(w.town, w.map, spec);
  const scene::Path path(w.map, route);
  for (const auto& f : out.frames) {
    for (const auto& o : f.objects) EXPECT_NE(o.track_token, inside.token) << "at " << f.timestamp_us;
    ASSERT_EQ(f.objects.size(), 1u);
    const double front = path.project_near(f.objects[0].center.point(), coming.s0, 10.0, 60.0).arc + 0.5 * coming.length;
    EXPECT_LT(front, len - 4.0) << "over the stop line at " << f.timestamp_us;  // stopped 4.5 m (+0.3) out, behind the line
  }
  const double v_first = out.frames.front().objects[0].speed();
  EXPECT_LE(v_first, std::sqrt(2.0 * 2.5 * (20.0 - 4.5 - 0.3)) + 1e-9);
  EXPECT_LT(out.frames.back().objects[0].speed(), 1e-9);
  EXPECT_EQ(out.agent_contacts, 0);
}

// Two agents that come to an all-way stop's conflicting approaches side by side in time,
// stop, and are released: one goes first, the other waits for it; both get through.
TEST(World, TwoCarsAtAnAllWayStopTakeTurns) {
  // The first town (from seed 5) with an all-way stop where two straight connectors cross.
  std::unique_ptr<Town> town;
  std::unique_ptr<scene::Map> map;
  MapId a = 0, b = 0;
  for (std::uint64_t seed = 5; seed < 25 && !a; ++seed) {
    town = std::make_unique<Town>(make_town(seed));
    map = std::make_unique<scene::Map>(town->map);
    auto length = [&](MapId id) { return scene::polyline_length(*map->baseline(id)); };
    for (const auto& lc : town->map.lane_connectors) {
      const ConnectorInfo& ci = town->connectors.at(lc.id);
      if (a || town->junctions[static_cast<size_t>(ci.junction)].control != Control::AllWayStop || ci.turn != Turn::Straight || length(lc.from_lane) < 40.0)
        continue;
      for (MapId o : ci.conflicts) {
        const scene::LaneConnector& lo = *map->lane_connector(o);
        if (town->connectors.at(o).turn == Turn::Straight && length(lo.from_lane) >= 40.0 &&
            std::abs(scene::wrap_angle(scene::pose_at(lo.baseline, 0.0).heading - scene::pose_at(lc.baseline, 0.0).heading)) > 1.0)
          a = lc.id, b = o;
      }
    }
  }
  ASSERT_NE(a, 0) << "no town from seeds 5-24 has an all-way stop with crossing straight connectors";
  auto length = [&](MapId id) { return scene::polyline_length(*map->baseline(id)); };
  WorldSpec spec;
  const scene::LaneConnector& la = *map->lane_connector(a);
  spec.vehicles.push_back(ego_on({la.from_lane}, length(la.from_lane) - 40.0, 0.0, 0.1));  // standing behind one of them, in sensor range
  for (const MapId id : {a, b}) {
    const scene::LaneConnector& lc = *map->lane_connector(id);
    VehicleSpec v;
    v.token = id == a ? "00000000000000f3" : "00000000000000f4";
    v.route = {lc.from_lane, id, lc.to_lane};
    v.s0 = length(lc.from_lane) - 25.0, v.v0 = 5.0, v.desired_speed = 6.0;  // the same distance out: they arrive together
    spec.vehicles.push_back(v);
  }
  spec.duration_s = 30.0;
  const SimulatedWorld out = simulate(*town, *map, spec);
  EXPECT_EQ(out.agent_contacts, 0);
  // Both through: each is last seen past its connector.
  for (const MapId id : {a, b}) {
    const scene::LaneConnector& lc = *map->lane_connector(id);
    const scene::Path p(*map, {lc.from_lane, id, lc.to_lane});
    const std::string token = id == a ? "00000000000000f3" : "00000000000000f4";
    double last_arc = 0.0;
    for (const auto& f : out.frames)
      for (const auto& o : f.objects)
        if (o.track_token == token) last_arc = p.project_near(o.center.point(), last_arc, 5.0, 40.0).arc;
    EXPECT_GT(last_arc, length(lc.from_lane) + length(id)) << token;
  }
}

// An expert too close to stop for the junction edge (committed) still stops short of a
// car standing across its path inside the junction.
TEST(World, ACommittedDriverStopsForACarStandingAcrossItsPath) {
  const TestTown w;
  // A straight connector without a stop sign or light, and a connector crossing it at
  // more than 1.2 rad where they meet (no leader, to the following rule).
  MapId mine = 0, theirs = 0;
  double cross = 0.0;
  for (const auto& lc : w.town.map.lane_connectors) {
    const ConnectorInfo& ci = w.town.connectors.at(lc.id);
    const Control k = w.town.junctions[static_cast<size_t>(ci.junction)].control;
    const bool stop_sign = k == Control::AllWayStop || (k == Control::MinorStop && ci.rank < 2);
    if (mine || lc.has_traffic_light() || stop_sign || ci.turn != Turn::Straight || w.length(lc.from_lane) < 60.0) continue;
    for (MapId o : ci.conflicts) {
      const scene::LaneConnector& lo = *w.map.lane_connector(o);
      if (lo.has_traffic_light() || mine) continue;
      double at = 0.0, best = INFINITY;
      for (double u = 0.0; u < w.length(o); u += 0.25) {
        const double d = scene::project(lc.baseline, scene::pose_at(lo.baseline, u).point()).distance;
        if (d < best) best = d, at = u;
      }
      const scene::Point q = scene::pose_at(lo.baseline, at).point();
      const double angle = scene::wrap_angle(scene::pose_at(lo.baseline, at).heading - scene::pose_at(lc.baseline, scene::project(lc.baseline, q).arc).heading);
      if (best < 0.5 && std::abs(angle) > 1.2 && std::abs(angle) < std::numbers::pi - 1.2) mine = lc.id, theirs = o, cross = at;
    }
  }
  ASSERT_NE(mine, 0);
  const scene::LaneConnector& lm = *w.map.lane_connector(mine);
  const scene::LaneConnector& lt = *w.map.lane_connector(theirs);
  WorldSpec spec;
  // 4 m short of the junction at 6 m/s: committed (it would need 4.5 m/s^2 to stop at the edge).
  const double len = w.length(lm.from_lane);
  spec.vehicles.push_back(ego_on({lm.from_lane, mine, lm.to_lane}, len - 4.0 - scene::kPacifica.front_length, 6.0, 6.0));
  VehicleSpec blocker;
  blocker.token = "00000000000000f5";
  blocker.route = {lt.from_lane, theirs, lt.to_lane};
  blocker.s0 = w.length(lt.from_lane) + cross, blocker.v0 = 0.0, blocker.desired_speed = 0.1;
  blocker.stop_at = blocker.s0 + 0.5 * blocker.length;  // it stands there
  spec.vehicles.push_back(blocker);
  spec.duration_s = 12.0;
  const SimulatedWorld out = simulate(w.town, w.map, spec);
  ASSERT_EQ(out.frames.back().objects.size(), 1u) << "the blocker stays in the world";
  const ExpertReport r = check_expert(w.map, out.frames);
  EXPECT_EQ(r.collisions, 0) << r.summary();
  EXPECT_LT(out.frames.back().ego.speed(), 1e-9);
}

// On a road of two lanes or more, the expert plans a lane change around an obstruction
// on its kerb lane: its route goes from that lane to the left neighbour and on through the
// same roadblocks; in the world it changes lanes when a gap comes and never touches it.
TEST(World, TheExpertChangesLanesAroundAnObstructionOnAMultiLaneRoad) {
  const Town town = make_town(9001);
  const scene::Map map(town.map);
  int planned = 0, made = 0;
  for (std::uint64_t seed = 1; seed < 400 && made < 2; ++seed) {
    std::mt19937_64 rng(seed);
    TokenSource tokens(seed);
    ScenarioPlan plan;
    try {
      plan = plan_scenario(town, map, "high_magnitude_speed", rng, tokens);
    } catch (const std::invalid_argument&) {
      continue;
    }
    const VehicleSpec& ego = plan.world.vehicles.front();
    ASSERT_TRUE(ego.is_ego);
    if (!ego.lane_change_passes) continue;
    ++planned;
    // The change: a kerb lane, then its left neighbour; an obstruction stands in the kerb lane, or a cyclist rides it.
    size_t k = 0;
    while (k + 1 < ego.route.size() && !(map.lane(ego.route[k]) && map.lane(ego.route[k + 1]) &&
                                          map.lane(ego.route[k])->roadblock_id == map.lane(ego.route[k + 1])->roadblock_id))
      ++k;
    ASSERT_LT(k + 1, ego.route.size());
    const scene::Lane& kerb = *map.lane(ego.route[k]);
    const scene::Lane& left = *map.lane(ego.route[k + 1]);
    EXPECT_EQ(left.lane_index + 1, kerb.lane_index);
    EXPECT_EQ(kerb.lane_index + 1, static_cast<int>(map.roadblock(kerb.roadblock_id)->lanes.size()));
    bool blocked = false;
    for (const StaticSpec& st : plan.world.statics)
      blocked |= std::abs(scene::project(kerb.baseline, st.pose.point()).lateral) < 0.5 * town.lane_width + 0.5 * st.width &&
                 scene::project(kerb.baseline, st.pose.point()).distance < 3.0;
    for (const VehicleSpec& v : plan.world.vehicles)  // or a cyclist rides there (overtake_cyclist)
      blocked |= v.type == scene::ObjectType::Bicycle && v.route.front() == kerb.id;
    EXPECT_TRUE(blocked);
    // Every step of the route is a real link: lane -> its connector -> that connector's lane, or a lane change.
    for (size_t i = 0; i + 1 < ego.route.size(); ++i) {
      const MapId a = ego.route[i], b = ego.route[i + 1];
      if (const auto* c = map.lane_connector(b)) EXPECT_EQ(c->from_lane, a);
      else if (const auto* c2 = map.lane_connector(a)) EXPECT_EQ(c2->to_lane, b);
      else EXPECT_EQ(map.lane(a)->roadblock_id, map.lane(b)->roadblock_id);
    }
    plan.world.duration_s = 30.0;
    const SimulatedWorld out = simulate(town, map, plan.world);
    const ExpertReport r = check_expert(map, out.frames);
    EXPECT_EQ(r.collisions, 0) << r.summary();
    EXPECT_LE(r.max_corner_outside, 0.0) << r.summary();
    if (out.expert.passes == 1) ++made;
  }
  EXPECT_GE(planned, 2);
  EXPECT_EQ(made, 2) << "of " << planned << " planned";
}

class GeneratedSuite : public ::testing::Test {
 protected:
  static inline fs::path dir_;
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("hoplan_suite_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    SuiteOptions o;
    o.per_type = 1;
    o.seed = 11;
    o.town_seed = 21;
    o.towns = 2;
    o.out_dir = dir_.string();
    o.threads = 2;
    generate_suite(o);
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
};

TEST_F(GeneratedSuite, TheReaderFindsEveryTypeAndEachTriggerHoldsAtItsTag) {
  const nuplan::Dataset d = nuplan::open_dataset(dir_.string());
  EXPECT_EQ(d.logs.size(), 14u);
  const auto refs = nuplan::find_scenarios(d, nuplan::ScenarioFilter::challenge());
  std::map<std::string, int> per_type;
  for (const auto& r : refs) per_type[r.type]++;
  EXPECT_EQ(per_type.size(), 14u);
  for (const auto& [t, n] : per_type) EXPECT_EQ(n, 1) << t;
  std::map<std::string, std::unique_ptr<scene::Map>> maps;
  for (const auto& r : refs) {
    auto& m = maps[r.map_name];
    if (!m) m = std::make_unique<scene::Map>(nuplan::read_map(d.maps_root, r.map_name));
    const scene::Map& map = *m;
    const nuplan::LogReader log(r.db_path);
    // The 20 Hz log around the tag, read back from disk.
    const int begin = r.frame - 20, end = std::min(static_cast<int>(log.clock().size()), r.frame + 140);
    const auto frames = log.read_frames(begin, end, 1);
    EXPECT_TRUE(trigger_holds(r.type, map, frames, r.frame - begin)) << r.type << " in " << r.log_name;
    // The tag searched while the world ran is the first frame from 6 s where the trigger
    // holds on the whole log.
    const auto whole = log.read_frames(0, static_cast<int>(log.clock().size()), 1);
    for (int k = static_cast<int>(kTagSearchBeginS / kLogDt); k < r.frame; ++k)
      ASSERT_FALSE(trigger_holds(r.type, map, whole, k)) << r.type << " holds at " << k << " before its tag " << r.frame;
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
  std::set<std::string> towns, maps;
  for (const auto& r : nuplan::find_scenarios(d, nuplan::ScenarioFilter::challenge())) {
    maps.insert(r.map_name);
    towns.insert(r.log_name.substr(r.log_name.rfind("_t")));
    const scene::Map map(nuplan::read_map(d.maps_root, r.map_name));
    const nuplan::LogReader log(r.db_path);
    const scene::Scenario s = nuplan::load_scenario(log, r);
    std::vector<scene::Frame> all = s.history;
    all.insert(all.end(), s.frames.begin(), s.frames.end());
    const ExpertReport rep = check_expert(map, all);
    // Logged as a sensor on the ego would see it: nothing beyond kSensorRange.
    for (const auto& f : all)
      for (const auto& o : f.objects) ASSERT_LE(scene::distance(o.center.point(), f.ego.rear_axle.point()), kSensorRange) << r.type;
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
  EXPECT_EQ(towns, (std::set<std::string>{"_t21", "_t22"}));  // dealt over both towns,
  EXPECT_EQ(maps, (std::set<std::string>{"us-nv-las-vegas-strip"}));  // which share the devkit's map
}

std::string bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

TEST(Suite, TheSameSeedsGiveByteIdenticalFilesWhateverTheThreads) {
  const fs::path a = fs::temp_directory_path() / ("hoplan_suite_a_" + std::to_string(::getpid()));
  const fs::path b = fs::temp_directory_path() / ("hoplan_suite_b_" + std::to_string(::getpid()));
  for (const auto& [dir, threads] : {std::pair{a, 2}, std::pair{b, 1}}) {  // a different schedule, the same bytes
    fs::remove_all(dir);
    SuiteOptions o;
    o.types = {"starting_left_turn", "changing_lane", "stationary_in_traffic", "waiting_for_pedestrian_to_cross"};
    o.seed = 11;
    o.town_seed = 31;
    o.towns = 2;
    o.out_dir = dir.string();
    o.threads = threads;
    generate_suite(o);
  }
  int files = 0;
  for (const auto& e : fs::recursive_directory_iterator(a)) {
    if (!e.is_regular_file()) continue;
    const fs::path other = b / fs::relative(e.path(), a);
    ASSERT_TRUE(fs::exists(other)) << other;
    EXPECT_TRUE(bytes(e.path()) == bytes(other)) << fs::relative(e.path(), a);
    ++files;
  }
  EXPECT_EQ(files, 4 + 4 + 1);  // logs, the devkit's four maps, version file
  fs::remove_all(a);
  fs::remove_all(b);
}

// The devkit layout (the default): GPKGMapsDB's four locations in the version file, each
// with a map; the towns side by side in the Las Vegas one, slot k 10 km per slot east and
// its ids k 10^7 on, so the two towns neither overlap nor share an id. The towns layout:
// one map per town, each where it lies alone, the same logs 10 km apart in slot 1.
TEST(Suite, DevkitLayoutHoldsTheDevkitsFourLocationsAndTheTownsSideBySide) {
  const fs::path dk = fs::temp_directory_path() / ("hoplan_suite_dk_" + std::to_string(::getpid()));
  const fs::path tw = fs::temp_directory_path() / ("hoplan_suite_tw_" + std::to_string(::getpid()));
  for (const auto& [dir, layout] : {std::pair{dk, MapLayout::Devkit}, std::pair{tw, MapLayout::Towns}}) {
    fs::remove_all(dir);
    SuiteOptions o;
    o.types = {"starting_left_turn", "changing_lane"};  // dealt one to each town
    o.seed = 12;
    o.town_seed = 41;
    o.towns = 2;
    o.layout = layout;
    o.out_dir = dir.string();
    o.threads = 2;
    generate_suite(o);
  }
  nlohmann::json versions;
  std::ifstream(dk / "maps" / "nuplan-maps-v1.0.json") >> versions;
  ASSERT_EQ(versions.size(), 4u);
  for (const DevkitLocation& loc : kDevkitLocations) {
    ASSERT_TRUE(versions.contains(loc.name)) << loc.name;
    EXPECT_EQ(versions[loc.name]["version"], loc.version);
    const scene::MapData m = nuplan::read_map((dk / "maps").string(), loc.name);
    EXPECT_EQ(m.utm_epsg, loc.utm_epsg) << loc.name;
    EXPECT_EQ(m.lanes.empty(), std::string(loc.name) != kDevkitTownsLocation) << loc.name;
  }
  const scene::MapData shared = nuplan::read_map((dk / "maps").string(), kDevkitTownsLocation);
  scene::Aabb box[2];
  std::set<scene::MapId> ids;
  for (const auto& l : shared.lanes) {
    const auto slot = l.id / kTownSlotIds;
    ASSERT_LT(slot, 2);
    for (const auto& p : l.polygon) box[slot].add(p);
    EXPECT_TRUE(ids.insert(l.id).second) << l.id;
  }
  EXPECT_FALSE(box[0].intersects(box[1]));
  EXPECT_EQ(shared.lanes.size(), nuplan::read_map((tw / "maps").string(), "hoplan-synth-town-41").lanes.size() +
                                     nuplan::read_map((tw / "maps").string(), "hoplan-synth-town-42").lanes.size());
  // The same scenarios in both layouts; slot 1's 10 km east.
  const auto a = nuplan::find_scenarios(nuplan::open_dataset(dk.string()), nuplan::ScenarioFilter::challenge());
  const auto b = nuplan::find_scenarios(nuplan::open_dataset(tw.string()), nuplan::ScenarioFilter::challenge());
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].token, b[i].token);
    EXPECT_EQ(a[i].map_name, kDevkitTownsLocation);
    const auto sa = nuplan::load_scenario(nuplan::LogReader(a[i].db_path), a[i]);
    const auto sb = nuplan::load_scenario(nuplan::LogReader(b[i].db_path), b[i]);
    const double east = b[i].map_name == "hoplan-synth-town-42" ? kTownSlotSpacing : 0.0;
    EXPECT_NEAR(sa.frames[40].ego.rear_axle.x - sb.frames[40].ego.rear_axle.x, east, 1e-6) << b[i].map_name;
    EXPECT_NEAR(sa.frames[40].ego.rear_axle.y - sb.frames[40].ego.rear_axle.y, 0.0, 1e-6);
  }
  fs::remove_all(dk);
  fs::remove_all(tw);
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
  // --overwrite replaces a suite, never a directory holding anything else.
  std::ofstream(out / "thesis.tex") << "years of work";
  o.overwrite = true;
  try {
    generate_suite(o);
    ADD_FAILURE() << "--overwrite deleted a directory that was not a suite";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("this directory holds other files"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::exists(out / "thesis.tex"));
  for (const auto& e : fs::directory_iterator(fs::temp_directory_path()))
    EXPECT_EQ(e.path().filename().string().find(out.filename().string() + ".partial"), std::string::npos);
  fs::remove_all(out);
}

}  // namespace
}  // namespace hoplan::synth
