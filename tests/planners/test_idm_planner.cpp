// The devkit IDMPlanner port, piece by piece against closed forms (its scores against the
// devkit's own are in tests/sim/test_simulation.cpp).
#include <gtest/gtest.h>

#include <cmath>

#include "host/sim/simulation.h"

#include "host/planners/idm_planner.h"
#include "host/planners/planners.h"

namespace hoplan::planners::devkit_idm {
namespace {

using scene::Point;

scene::Polygon rect(double x0, double y0, double x1, double y1) { return {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}; }

// Roadblock 10: lanes 1 (left, y = 3.5) and 2 (right, y = 0) along +x over [0, 100];
// roadblock connector 20: connector 21 from lane 2 straight on to lane 3 over [100, 120];
// roadblock 30: lane 3 over [120, 220]. Connector 22 (roadblock connector 25, not on the
// route) turns right off lane 2 to lane 5 (roadblock 40), which runs south.
scene::Map test_map() {
  scene::MapData m;
  auto lane = [&](scene::MapId id, scene::MapId rb, double x0, double x1, double y) {
    scene::Lane l;
    l.id = id;
    l.roadblock_id = rb;
    for (double x = x0; x <= x1 + 1e-9; x += 5.0) l.baseline.push_back({x, y});
    l.polygon = rect(x0, y - 1.75, x1, y + 1.75);
    l.speed_limit = 15.0;
    m.lanes.push_back(l);
  };
  lane(1, 10, 0, 100, 3.5);
  lane(2, 10, 0, 100, 0.0);
  lane(3, 30, 120, 220, 0.0);
  {
    scene::Lane l;  // lane 5: south along x = 130 from y = -30 to -130
    l.id = 5, l.roadblock_id = 40;
    for (double y = -30; y >= -130; y -= 5.0) l.baseline.push_back({130, y});
    l.polygon = rect(128.25, -130, 131.75, -30);
    l.speed_limit = 15.0;
    m.lanes.push_back(l);
  }
  m.lanes[1].outgoing = {21, 22};
  scene::LaneConnector c;
  c.id = 21, c.roadblock_connector_id = 20, c.from_lane = 2, c.to_lane = 3;
  c.baseline = {{100, 0}, {110, 0}, {120, 0}};
  c.polygon = rect(100, -1.75, 120, 1.75);
  m.lane_connectors.push_back(c);
  // Connector 22: a quarter circle of 30 m turning right from (100, 0) to (130, -30).
  c.id = 22, c.roadblock_connector_id = 25, c.to_lane = 5;
  c.baseline.clear();
  scene::Polygon outer, inner;
  for (int d = 0; d <= 90; d += 3) {
    const double a = d * M_PI / 180.0;
    c.baseline.push_back({100 + 30 * std::sin(a), -30 + 30 * std::cos(a)});
    outer.push_back({100 + 31.75 * std::sin(a), -30 + 31.75 * std::cos(a)});
    inner.push_back({100 + 28.25 * std::sin(a), -30 + 28.25 * std::cos(a)});
  }
  c.polygon = outer;
  c.polygon.insert(c.polygon.end(), inner.rbegin(), inner.rend());
  m.lane_connectors.push_back(c);
  m.roadblocks.push_back({10, rect(0, -1.75, 100, 5.25), {1, 2}});
  m.roadblocks.push_back({30, rect(120, -1.75, 220, 1.75), {3}});
  m.roadblocks.push_back({40, rect(128.25, -130, 131.75, -30), {5}});
  scene::RoadblockConnector rc;
  rc.id = 20, rc.from_roadblock = 10, rc.to_roadblock = 30, rc.lane_connectors = {21};
  rc.polygon = rect(100, -1.75, 120, 1.75);
  m.roadblock_connectors.push_back(rc);
  rc.id = 25, rc.to_roadblock = 40, rc.lane_connectors = {22};
  rc.polygon = c.polygon;
  m.roadblock_connectors.push_back(rc);
  return scene::Map(std::move(m));
}
const std::vector<scene::MapId> kRoute{10, 20, 30};

scene::EgoState ego_with_center(double x, double y, double heading = 0.0) {
  const double d = scene::kPacifica.center_offset();
  scene::EgoState e;
  e.rear_axle = {x - d * std::cos(heading), y - d * std::sin(heading), heading};
  return e;
}

EdgePath route_path(const scene::Map& map, const std::vector<scene::MapId>& edges) {
  std::vector<scene::Pose> states;
  for (scene::MapId e : edges) {
    const auto d = discrete_baseline(*map.baseline(e));
    states.insert(states.end(), d.begin(), d.end());
  }
  return EdgePath(std::move(states));
}

TEST(DevkitIdm, DiscreteBaselineHeadsToTheNextVertexAndTheLastRepeats) {
  const auto d = discrete_baseline({{0, 0}, {1, 0}, {1, 1}});
  ASSERT_EQ(d.size(), 3u);
  EXPECT_DOUBLE_EQ(d[0].heading, 0.0);
  EXPECT_DOUBLE_EQ(d[1].heading, M_PI / 2);
  EXPECT_DOUBLE_EQ(d[2].heading, M_PI / 2);
}

// create_path_from_se2's quirks: the repeated joint state is dropped (its first copy) and so
// is the last state; the projection still runs over every state.
TEST(DevkitIdm, EdgePathDropsRepeatedAndLastStatesAsTheDevkit) {
  const EdgePath p({{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {2, 0, 0}, {3, 0, 0}});
  EXPECT_DOUBLE_EQ(p.start_progress(), 0.0);
  EXPECT_DOUBLE_EQ(p.end_progress(), 2.0);
  EXPECT_DOUBLE_EQ(p.project({2.5, 1.0}), 2.5);
  EXPECT_DOUBLE_EQ(p.state_at(1.25).x, 1.25);
  EXPECT_DOUBLE_EQ(p.state_at(9.0).x, 2.0);  // clamped
  // trim: the state at the start, those strictly between, the state at the end.
  const auto t = p.trim(0.5, 1.5);
  ASSERT_EQ(t.size(), 3u);
  EXPECT_DOUBLE_EQ(t[0].x, 0.5);
  EXPECT_DOUBLE_EQ(t[1].x, 1.0);
  EXPECT_DOUBLE_EQ(t[2].x, 1.5);
  // Past the end: the last two states.
  const auto end = p.trim(2.0, 2.0);
  ASSERT_EQ(end.size(), 2u);
  EXPECT_DOUBLE_EQ(end[1].x, 2.0);
}

TEST(DevkitIdm, EdgePathOfOneSegmentKeepsBothEnds) {
  const EdgePath p({{0, 0, 0}, {4, 0, 0}});
  EXPECT_DOUBLE_EQ(p.end_progress(), 4.0);
  EXPECT_THROW(EdgePath({{1, 1, 0}, {1, 1, 0}}), std::invalid_argument);
}

TEST(DevkitIdm, EdgePathInterpolatesHeadingAcrossTheWrap) {
  const EdgePath p({{0, 0, M_PI - 0.1}, {1, 0, -M_PI + 0.1}, {2, 0, -M_PI + 0.1}});
  EXPECT_NEAR(std::abs(p.state_at(0.5).heading), M_PI, 1e-12);
}

TEST(DevkitIdm, StartingEdgeHoldsTheCentreElseIsNearestTheFootprint) {
  const scene::Map map = test_map();
  EXPECT_EQ(starting_edge(map, kRoute, ego_with_center(20, 0.3)), 2);
  EXPECT_EQ(starting_edge(map, kRoute, ego_with_center(20, 3.2)), 1);
  EXPECT_EQ(starting_edge(map, kRoute, ego_with_center(20, -6.0)), 2);  // off the road: the nearest
  EXPECT_EQ(starting_edge(map, kRoute, ego_with_center(110, 0.0)), 21);  // in the second roadblock
  // One roadblock (the devkit asserts two): searched in that one; none of the map: an error.
  EXPECT_EQ(starting_edge(map, {10}, ego_with_center(20, 0)), 2);
  EXPECT_THROW(starting_edge(map, {99}, ego_with_center(20, 0)), std::invalid_argument);
}

TEST(DevkitIdm, BreadthFirstRouteFollowsTheRouteOrFallsBackToTheDeepestEdge) {
  const scene::Map map = test_map();
  const RoutePlan a = breadth_first_route(map, 2, kRoute);
  EXPECT_TRUE(a.found);
  EXPECT_EQ(a.edges, (std::vector<scene::MapId>{2, 21, 3}));
  // From the connector (the route's second roadblock) the target depth is one less.
  const RoutePlan b = breadth_first_route(map, 21, kRoute);
  EXPECT_TRUE(b.found);
  EXPECT_EQ(b.edges, (std::vector<scene::MapId>{21, 3}));
  // Lane 1 leads nowhere: not found, the path is the lane itself.
  const RoutePlan c = breadth_first_route(map, 1, kRoute);
  EXPECT_FALSE(c.found);
  EXPECT_EQ(c.edges, (std::vector<scene::MapId>{1}));
  // A route of one roadblock: the starting edge is the whole plan.
  const RoutePlan d = breadth_first_route(map, 2, {10});
  EXPECT_TRUE(d.found);
  EXPECT_EQ(d.edges, (std::vector<scene::MapId>{2}));
}

// Closed forms of the forward-Euler IDM step (s* = s0 + v T + v dv / (2 sqrt(a b))).
TEST(DevkitIdm, IdmStepClosedForms) {
  const Parameters p;
  // From rest on a free road 1 km long: a = 1 (1 - (1 / 1000)^2).
  const IdmStep go = idm_step(p, 0.0, {1000.0, 0.0, 0.0}, 0.5);
  EXPECT_DOUBLE_EQ(go.progress, 0.0);
  EXPECT_NEAR(go.velocity, 0.5 * (1.0 - 1e-6), 1e-12);
  // At 10 m/s (the target) 20 m behind a car at 10 m/s: s* = 1 + 15 = 16, a = -(16/20)^2.
  const IdmStep follow = idm_step(p, 10.0, {20.0, 10.0, 0.0}, 0.5);
  EXPECT_DOUBLE_EQ(follow.progress, 5.0);
  EXPECT_NEAR(follow.velocity, 10.0 - 0.5 * 0.64, 1e-12);
  // Closing on a stopped car 5 m away: clamped to -3 m/s^2.
  EXPECT_DOUBLE_EQ(idm_step(p, 10.0, {5.0, 0.0, 0.0}, 0.5).velocity, 8.5);
  // The free road's lead counts its half car length back; never below rest.
  EXPECT_DOUBLE_EQ(idm_step(p, 1.0, {1.0, 0.0, 2.5}, 0.5).velocity, 0.0);
}

TEST(DevkitIdm, LeaderIsTheNearestEntryOnThePathAhead) {
  const scene::Map map = test_map();
  const EdgePath path = route_path(map, {2, 21, 3});
  const scene::Pose center{10.0, 0.0, 0.0};
  const double front = 10.0 + 0.5 * scene::kPacifica.length();
  auto car = [](double x, double y, double speed, double heading) {
    scene::TrackedObject o;
    o.track_token = std::to_string(x) + std::to_string(y);
    o.center = {x, y, heading};
    o.length = 4.5, o.width = 2.0;
    o.vx = speed * std::cos(heading), o.vy = speed * std::sin(heading);
    return o;
  };
  const scene::EgoState ego = ego_with_center(10.0, 0.0);
  // A car 30 m ahead at 8 m/s, heading 0.2 rad off: the gap between the boxes' faces
  // (its rear corner at x = 40 - 2.25 cos 0.2 - 1 sin 0.2), its speed along the ego's heading.
  {
    const auto occ = occupancy_map(ego, {car(40, 0, 8.0, 0.2)}, {}, map, {2, 21, 3}, 40.0);
    const Lead l = leading_object(path, 10.0, center, occ, 80.0);
    EXPECT_NEAR(l.progress, 40.0 - 2.25 * std::cos(0.2) - 1.0 * std::sin(0.2) - front, 1e-9);
    EXPECT_NEAR(l.velocity, 8.0 * std::cos(0.2), 1e-12);
    EXPECT_EQ(l.length_rear, 0.0);
  }
  // In the next lane, behind the ego, or beyond the 40 m radius: the free road (the path's
  // end, 200 m on of which the devkit drops the last vertex, half a car back).
  for (const auto& o : {car(40, 3.5, 8, 0), car(0, 0, 8, 0), car(52, 0, 0, 0)}) {
    const auto occ = occupancy_map(ego, {o}, {}, map, {2, 21, 3}, 40.0);
    const Lead l = leading_object(path, 10.0, center, occ, 80.0);
    EXPECT_NEAR(l.progress, path.end_progress() - 10.0, 1e-9);
    EXPECT_EQ(l.velocity, 0.0);
    EXPECT_NEAR(l.length_rear, 0.5 * scene::kPacifica.length(), 1e-12);
  }
  // A static object ahead: speed 0.
  {
    auto cone = car(30, 0.5, 0, 0);
    cone.type = scene::ObjectType::TrafficCone;
    cone.length = cone.width = 0.5;
    const auto occ = occupancy_map(ego, {cone}, {}, map, {2, 21, 3}, 40.0);
    const Lead l = leading_object(path, 10.0, center, occ, 80.0);
    EXPECT_NEAR(l.progress, 30.0 - 0.25 - front, 1e-9);
    EXPECT_EQ(l.velocity, 0.0);
  }
  // A red light on the route's connector 47.4 m ahead of the ego's front; red off the
  // route (connector 22), or beyond the 80 m looked ahead: ignored.
  {
    const scene::Pose c50{50.0, 0.0, 0.0};
    const std::vector<scene::TrafficLight> red{{21, scene::LightStatus::Red}};
    const auto occ = occupancy_map(ego_with_center(50, 0), {}, red, map, {2, 21, 3}, 40.0);
    const Lead l = leading_object(path, 50.0, c50, occ, 80.0);
    EXPECT_NEAR(l.progress, 100.0 - (50.0 + 0.5 * scene::kPacifica.length()), 1e-9);
    EXPECT_EQ(l.velocity, 0.0);
    const auto occ_off = occupancy_map(ego_with_center(50, 0), {}, std::vector<scene::TrafficLight>{{22, scene::LightStatus::Red}}, map,
                                       {2, 21, 3}, 40.0);
    EXPECT_TRUE(occ_off.empty());
    const auto far = leading_object(path, 10.0, center, occ, 80.0);
    EXPECT_EQ(far.length_rear, 0.5 * scene::kPacifica.length());
  }
}

// The planner end to end on the test map: from rest on lane 2 it follows 2 -> 21 -> 3 at
// the first lane's speed limit, every pose on y = 0, rear-axle poses behind the centres.
TEST(DevkitIdm, PlannerDrivesTheBreadthFirstRouteFromRest) {
  const scene::Map map = test_map();
  auto planner = make_idm();
  sim::PlannerInitialization init;
  init.route_roadblock_ids = kRoute;
  init.map = &map;
  planner->initialize(init);
  const std::vector<scene::EgoState> history{ego_with_center(20.0, 0.4)};
  const std::vector<std::vector<scene::TrackedObject>> objects{{}};
  sim::PlannerInput in;
  in.ego_history = history;
  in.observation_history = objects;
  const sim::Trajectory t = planner->compute_trajectory(in);
  // The first pose: the ego's centre projected on the path (y = 0), as a rear-axle pose.
  const auto first = t.at(0);
  EXPECT_NEAR(first.y, 0.0, 1e-12);
  EXPECT_NEAR(first.x, 20.0 - scene::kPacifica.center_offset(), 1e-9);
  // Forward Euler from rest: v_k = v_{k-1} + 0.5 a, x_k = x_{k-1} + 0.5 v_{k-1}: the second
  // knot is where the first step's speed (0.5 (1 - (1/15)^4 - (1/s)^2)) carried it.
  const auto second = t.at(1'000'000);
  EXPECT_GT(second.x, first.x);
  EXPECT_LT(second.x, first.x + 0.5 * 0.5 + 1e-9);
  EXPECT_NEAR(second.y, 0.0, 1e-12);
  EXPECT_EQ(planner->last_step_report()->fallback, "");

  // From lane 1, which leads nowhere, the devkit's warning is named in the step record.
  auto stuck = make_idm();
  stuck->initialize(init);
  const std::vector<scene::EgoState> left{ego_with_center(20.0, 3.5)};
  in.ego_history = left;
  const sim::Trajectory t1 = stuck->compute_trajectory(in);
  EXPECT_NEAR(t1.at(8'000'000).y, 3.5, 1e-12);
  EXPECT_NE(stuck->last_step_report()->fallback.find("longest route"), std::string::npos);
}

// A 15 s scenario on the test map: the ego at `ego_x` on lane 2 at `v0`, a vehicle (4.5 x
// 2 m) at `lead_x` on lane 2 at `lead_v` if lead_x > 0, connector 21's light `light`.
scene::Scenario scenario_on_test_map(double ego_x, double v0, double lead_x, double lead_v, scene::LightStatus light,
                                     std::vector<scene::MapId> route) {
  scene::Scenario s;
  s.token = "test";
  s.route_roadblock_ids = std::move(route);
  auto frame = [&](int k) {
    const double t = 0.1 * k;
    scene::Frame f;
    f.timestamp_us = static_cast<std::int64_t>(k) * 100'000;
    f.ego = ego_with_center(ego_x + v0 * t, 0.0);
    f.ego.timestamp_us = f.timestamp_us;
    f.ego.vx = v0;
    if (lead_x > 0) {
      scene::TrackedObject o;
      o.track_token = "lead";
      o.center = {lead_x + lead_v * t, 0.0, 0.0};
      o.length = 4.5, o.width = 2.0;
      o.vx = lead_v;
      f.objects.push_back(o);
    }
    f.lights.push_back({21, light});
    return f;
  };
  for (int k = -21; k < 0; ++k) s.history.push_back(frame(k));
  for (int k = 0; k < 151; ++k) s.frames.push_back(frame(k));
  return s;
}

double front_x(const scene::EgoState& e) { return e.rear_axle.x + scene::kPacifica.front_length; }

// What the devkit's IDM must do, in closed form. Before a red connector 27.4 m ahead it
// comes to rest within the minimum gap s0 = 1 m of its polygon and never enters it: below
// s0 the gap is clamped to s0, where a = 1 - (s0 / s0)^2 = 0 at rest, so an approach that
// overshoots s0 stays where it stopped (measured: 0.63 m short).
TEST(DevkitIdmClosedLoop, StopsTheMinimumGapShortOfARedConnector) {
  const scene::Map map = test_map();
  auto planner = make_idm();
  const auto s = scenario_on_test_map(70.0, 0.0, 0.0, 0.0, scene::LightStatus::Red, kRoute);
  const auto h = sim::simulate(s, map, *planner, sim::Challenge::ClosedLoopNonReactive);
  ASSERT_FALSE(h.failed) << h.failure;
  double max_front = 0.0;
  for (const auto& x : h.samples) max_front = std::max(max_front, front_x(x.ego));
  EXPECT_LT(max_front, 100.0);
  EXPECT_GE(front_x(h.samples.back().ego), 99.0 - 0.05);
  EXPECT_LT(h.samples.back().ego.speed(), 0.05);
}

// Behind a lead at a steady 5 m/s (target 15 m/s, the lane's limit) it closes from 15.2 m
// and settles at 5 m/s, further back than the IDM's own equilibrium gap (s0 + v T) /
// sqrt(1 - (v / v0)^4) = 8.55 m: the devkit holds the lead still over the 8 s plan, so the
// plan's second step already sees the gap 2.5 m shorter and brakes, and the tracker follows
// that. Measured: 9.81 m at 14 s, 9.68 m at the closest.
TEST(DevkitIdmClosedLoop, SettlesAtTheEquilibriumGapBehindASteadyLead) {
  const scene::Map map = test_map();
  auto planner = make_idm();
  const auto s = scenario_on_test_map(20.0, 5.0, 40.0, 5.0, scene::LightStatus::Green, kRoute);
  const auto h = sim::simulate(s, map, *planner, sim::Challenge::ClosedLoopNonReactive);
  ASSERT_FALSE(h.failed) << h.failure;
  const auto& last = h.samples.back();
  const double lead_rear = last.objects.at(0).center.x - 2.25;
  const double want = (1.0 + 5.0 * 1.5) / std::sqrt(1.0 - std::pow(5.0 / 15.0, 4));
  double closest = INFINITY;
  for (const auto& x : h.samples) closest = std::min(closest, x.objects.at(0).center.x - 2.25 - front_x(x.ego));
  EXPECT_GT(closest, want);
  EXPECT_LT(lead_rear - front_x(last.ego), want + 2.5);
  EXPECT_NEAR(last.ego.speed(), 5.0, 0.1);
}

// With the route turning right (10 -> 25 -> 40) it takes connector 22's quarter circle onto
// lane 5 and drives south along x = 130, never more than 1 m off the lanes' centrelines
// (measured: 0.74 m at most, in the turn at 8 m/s, the controller's tracking).
TEST(DevkitIdmClosedLoop, TakesTheRoutesTurnAtTheIntersection) {
  const scene::Map map = test_map();
  auto planner = make_idm();
  const auto s = scenario_on_test_map(60.0, 8.0, 0.0, 0.0, scene::LightStatus::Green, {10, 25, 40});
  const auto h = sim::simulate(s, map, *planner, sim::Challenge::ClosedLoopNonReactive);
  ASSERT_FALSE(h.failed) << h.failure;
  const EdgePath path = route_path(map, {2, 22, 5});
  for (const auto& x : h.samples) {
    const scene::Point c = scene::center_of(x.ego.rear_axle);
    const double along = path.project(c);
    EXPECT_LT(scene::distance(c, path.state_at(along).point()), 1.0) << x.iteration;
  }
  const scene::Pose end = h.samples.back().ego.rear_axle;
  EXPECT_NEAR(end.x, 130.0, 0.5);
  EXPECT_LT(end.y, -40.0);
  EXPECT_NEAR(end.heading, -M_PI / 2, 0.05);
}

}  // namespace
}  // namespace hoplan::planners::devkit_idm
