// Golden tests per metric: hand-built histories on a hand-built map with known scores,
// on both sides of every threshold, and the aggregation.
#include <gtest/gtest.h>

#include <cmath>

#include "host/metrics/metrics.h"
#include "host/metrics/savgol.h"
#include "host/scene/vehicle.h"

namespace hoplan::metrics {
namespace {

using scene::Point;

// Two eastbound lanes (y in [-1.75, 1.75] and [1.75, 5.25]) from x = -100 to 400 in one
// roadblock, 10 m/s limit; the road segment is exactly the two lanes.
scene::Map road() {
  scene::MapData m;
  for (int i = 0; i < 2; ++i) {
    scene::Lane l;
    l.id = 11 + i;
    l.roadblock_id = 21;
    l.lane_index = 1 - i;
    const double y0 = -1.75 + 3.5 * i, y1 = y0 + 3.5;
    l.baseline = {{-100.0, 0.5 * (y0 + y1)}, {400.0, 0.5 * (y0 + y1)}};
    l.polygon = {{-100, y0}, {400, y0}, {400, y1}, {-100, y1}};
    l.speed_limit = 10.0;
    m.lanes.push_back(l);
  }
  m.roadblocks.push_back({21, {{-100, -1.75}, {400, -1.75}, {400, 5.25}, {-100, 5.25}}, {12, 11}});
  m.road_segments.push_back({31, {{-100, -1.75}, {400, -1.75}, {400, 5.25}, {-100, 5.25}}});
  return scene::Map(m);
}

scene::Frame frame(int k, double x, double y, double v, double heading = 0.0) {
  scene::Frame f;
  f.timestamp_us = 1'000'000'000 + 100'000LL * k;
  f.ego.timestamp_us = f.timestamp_us;
  f.ego.rear_axle = {x, y, heading};
  f.ego.vx = v;
  return f;
}

// The expert: 10 m/s along lane 11 for 151 iterations.
scene::Scenario expert() {
  scene::Scenario s;
  s.token = "0000000000000001";
  s.type = "test";
  for (int k = 0; k < 151; ++k) s.frames.push_back(frame(k, 1.0 * k, 0.0, 10.0));
  s.route_roadblock_ids = {21};
  return s;
}

// A history of 150 samples, ego given per sample.
template <class F>
sim::SimulationHistory history(F ego_at) {
  sim::SimulationHistory h;
  for (int k = 0; k < 150; ++k) {
    sim::Sample smp;
    smp.iteration = k;
    const scene::Frame f = ego_at(k);
    smp.ego = f.ego;
    smp.objects = f.objects;
    h.samples.push_back(std::move(smp));
  }
  return h;
}

scene::TrackedObject object(const std::string& token, scene::ObjectType type, double x, double y, double v = 0.0) {
  scene::TrackedObject o;
  o.track_token = token;
  o.type = type;
  o.center = {x, y, 0.0};
  o.length = type == scene::ObjectType::TrafficCone ? 0.5 : 4.5;
  o.width = type == scene::ObjectType::TrafficCone ? 0.5 : 2.0;
  o.vx = v;
  return o;
}

TEST(Savgol, PolynomialsOfTheFilterOrderPassThroughExactly) {
  std::vector<double> t, y;
  for (int i = 0; i < 40; ++i) t.push_back(0.1 * i), y.push_back(3.0 * t.back() * t.back() - 2.0 * t.back() + 1.0);
  for (int w : {5, 9, 15}) {
    const auto s = savgol_filter(y, w, 2);
    const auto d = approximate_derivatives(y, t, w, 2, 1);
    for (size_t i = 0; i < y.size(); ++i) {
      EXPECT_NEAR(s[i], y[i], 1e-9) << "window " << w << " at " << i;
      EXPECT_NEAR(d[i], 6.0 * t[i] - 2.0, 1e-7) << "window " << w << " at " << i;
    }
  }
  // An even window evaluates half a sample late in the interior (scipy's alignment):
  // on a line y = i it returns i + 0.5 there, the edges come from the fitted polynomial.
  std::vector<double> line;
  for (int i = 0; i < 20; ++i) line.push_back(i);
  const auto s8 = savgol_filter(line, 8, 1);
  EXPECT_NEAR(s8[2], 2.0, 1e-9);
  EXPECT_NEAR(s8[10], 10.5, 1e-9);
  EXPECT_NEAR(s8[18], 18.0, 1e-9);
  // The quadratic again through the even window: the interior is the polynomial at t + 0.05.
  const auto q8 = savgol_filter(y, 8, 2);
  for (size_t i = 4; i + 4 < y.size(); ++i) EXPECT_NEAR(q8[i], 3.0 * (t[i] + 0.05) * (t[i] + 0.05) - 2.0 * (t[i] + 0.05) + 1.0, 1e-9);
  EXPECT_NEAR(percentile({1, 2, 3, 4, 5}, 90.0), 4.6, 1e-12);
}

TEST(Metrics, DrivingLikeTheExpertScoresTheExpertsProgressRatio) {
  const scene::Map map = road();
  const auto s = expert();
  const auto m = closed_loop_metrics(s, map, history([](int k) { return frame(k, 1.0 * k, 0.0, 10.0); }));
  // Ego centres over samples 0..149 (149 m), expert over 151 iterations (150 m).
  EXPECT_NEAR(m.metric("ego_progress_along_expert_route").statistic("ego_total_progress_along_route"), 149.0, 1e-9);
  EXPECT_NEAR(m.metric("ego_progress_along_expert_route").statistic("expert_total_progress_along_route"), 150.0, 1e-9);
  EXPECT_NEAR(*m.metric("ego_progress_along_expert_route").score, 149.0 / 150.0, 1e-12);
  for (const char* name : {"no_ego_at_fault_collisions", "drivable_area_compliance", "time_to_collision_within_bound", "speed_limit_compliance",
                           "ego_is_comfortable", "ego_is_making_progress", "driving_direction_compliance"})
    EXPECT_EQ(*m.metric(name).score, 1.0) << name;
  EXPECT_NEAR(m.score, (5.0 * 149.0 / 150.0 + 5.0 + 4.0 + 2.0) / 16.0, 1e-12);
}

TEST(Metrics, SpeedLimitIntegratesTheOverspeed) {
  const scene::Map map = road();
  const auto s = expert();
  // 1.115 m/s over the limit all along: 1 - (150 x 1.115 x 0.1) / (2.23 x 14.9).
  auto m = closed_loop_metrics(s, map, history([](int k) { return frame(k, 1.1115 * k, 0.0, 11.115); }));
  EXPECT_NEAR(*m.metric("speed_limit_compliance").score, 1.0 - 150 * 1.115 * 0.1 / (2.23 * 14.9), 1e-9);
  m = closed_loop_metrics(s, map, history([](int k) { return frame(k, 1.223 * k, 0.0, 12.23); }));
  EXPECT_EQ(*m.metric("speed_limit_compliance").score, 0.0);
  m = closed_loop_metrics(s, map, history([](int k) { return frame(k, 1.0 * k, 0.0, 9.99); }));
  EXPECT_EQ(*m.metric("speed_limit_compliance").score, 1.0);
}

TEST(Metrics, AtFaultCollisionsByTypeAndGroup) {
  const scene::Map map = road();
  const auto s = expert();
  // A stopped car 20 m ahead in the lane: the ego drives into it (STOPPED_TRACK, at fault).
  auto into_car = [](int k) {
    scene::Frame f = frame(k, 1.0 * k, 0.0, 10.0);
    f.objects.push_back(object("00000000000000c1", scene::ObjectType::Vehicle, 80.0, 0.0));
    return f;
  };
  auto m = closed_loop_metrics(s, map, history(into_car));
  EXPECT_EQ(*m.metric("no_ego_at_fault_collisions").score, 0.0);
  EXPECT_EQ(m.metric("no_ego_at_fault_collisions").statistic("number_of_at_fault_collisions_with_vehicles"), 1.0);
  EXPECT_EQ(*m.metric("time_to_collision_within_bound").score, 0.0);
  EXPECT_EQ(m.score, 0.0);
  // The ego standing still, a car driving into it from behind: STOPPED_EGO, not at fault.
  auto hit_from_behind = [](int k) {
    scene::Frame f = frame(k, 50.0, 0.0, 0.0);
    f.objects.push_back(object("00000000000000c2", scene::ObjectType::Vehicle, 20.0 + 0.5 * k, 0.0, 5.0));
    return f;
  };
  m = closed_loop_metrics(s, map, history(hit_from_behind));
  EXPECT_EQ(*m.metric("no_ego_at_fault_collisions").score, 1.0);
  // One cone hit while moving: 0.5; two: 0.
  auto cones = [](int n) {
    return [n](int k) {
      scene::Frame f = frame(k, 1.0 * k, 0.0, 10.0);
      for (int c = 0; c < n; ++c) f.objects.push_back(object("00000000000000d" + std::to_string(c), scene::ObjectType::TrafficCone, 60.0 + 30.0 * c, 0.0));
      return f;
    };
  };
  EXPECT_EQ(*closed_loop_metrics(s, map, history(cones(1))).metric("no_ego_at_fault_collisions").score, 0.5);
  EXPECT_EQ(*closed_loop_metrics(s, map, history(cones(2))).metric("no_ego_at_fault_collisions").score, 0.0);
}

TEST(Metrics, TimeToCollisionThreshold) {
  const scene::Map map = road();
  const auto s = expert();
  // A car ahead at the same 10 m/s: TTC infinite. One stopped 25 m ahead of the front
  // bumper at frame 0 only: TTC 2.5 s > 0.95 (30 m would be beyond the 2.9 s projection:
  // infinite). One 5 m ahead: 0.5 s < 0.95.
  auto ahead = [](double gap, double v) {
    return [gap, v](int k) {
      scene::Frame f = frame(k, 1.0 * k, 0.0, 10.0);
      if (k == 0 || v > 0.0) f.objects.push_back(object("00000000000000e1", scene::ObjectType::Vehicle, 1.0 * k + 4.049 + gap + 2.25, 0.0, v));
      return f;
    };
  };
  auto m = closed_loop_metrics(s, map, history(ahead(20.0, 10.0)));
  EXPECT_EQ(*m.metric("time_to_collision_within_bound").score, 1.0);
  EXPECT_TRUE(std::isinf(m.metric("time_to_collision_within_bound").statistic("min_time_to_collision")));
  m = closed_loop_metrics(s, map, history(ahead(25.0, 0.0)));
  EXPECT_EQ(*m.metric("time_to_collision_within_bound").score, 1.0);
  EXPECT_NEAR(m.metric("time_to_collision_within_bound").statistic("min_time_to_collision"), 2.5, 0.101);
  m = closed_loop_metrics(s, map, history(ahead(30.0, 0.0)));
  EXPECT_TRUE(std::isinf(m.metric("time_to_collision_within_bound").statistic("min_time_to_collision")));
  m = closed_loop_metrics(s, map, history(ahead(5.0, 0.0)));
  EXPECT_EQ(*m.metric("time_to_collision_within_bound").score, 0.0);
  EXPECT_NEAR(m.metric("time_to_collision_within_bound").statistic("min_time_to_collision"), 0.5, 0.101);
}

TEST(Metrics, FrameTimeToCollisionClosedForm) {
  // The ego's rear axle at the origin heading +x at 10 m/s, its front bumper 4.049 m ahead.
  // A stopped car whose back lies 10.05 m beyond the bumper is met at the first 0.1 s step
  // past 1.005 s: 1.1 s. One coming the other way at 10 m/s closes at 20 m/s: 0.6 s.
  const double front = scene::kPacifica.front_length;
  std::vector<scene::TrackedObject> objects{object("00000000000000e1", scene::ObjectType::Vehicle, front + 10.05 + 2.25, 0.0, 0.0)};
  const scene::Pose ego{0.0, 0.0, 0.0};
  EXPECT_NEAR(metrics::frame_time_to_collision(ego, 10.0, objects, false), 1.1, 1e-9);
  EXPECT_TRUE(std::isinf(metrics::frame_time_to_collision(ego, 0.0, objects, false)));  // a standing ego
  const scene::TrackedObject* hit = nullptr;
  objects[0].center.heading = M_PI;
  objects[0].vx = -10.0;
  EXPECT_NEAR(metrics::frame_time_to_collision(ego, 10.0, objects, false, {}, &hit), 0.6, 1e-9);
  EXPECT_EQ(hit, &objects[0]);
  // A pedestrian 4 m beyond the bumper and 4 m to the left (26 degrees off the heading from
  // the rear axle: counted) walks right across the path at 2 m/s while the ego goes 3 m/s:
  // the ego's front reaches its near side (7.75 m) after 1.23 s, its near side the ego's
  // left (1.15 m) after 1.28 s: met at the 1.3 s step. At 45 degrees (8.05 m to the left,
  // walking 4 m/s: met at the 1.7 s step) it counts only with `wide`.
  scene::TrackedObject ped = object("00000000000000e2", scene::ObjectType::Pedestrian, front + 4.0, 4.0, 0.0);
  ped.length = ped.width = 0.6;
  ped.center.heading = -M_PI / 2;
  ped.vy = -2.0;
  EXPECT_NEAR(metrics::frame_time_to_collision(ego, 3.0, std::span(&ped, 1), false), 1.3, 1e-9);
  ped.center.y = front + 4.0;
  ped.vy = -4.0;
  EXPECT_TRUE(std::isinf(metrics::frame_time_to_collision(ego, 3.0, std::span(&ped, 1), false)));
  EXPECT_NEAR(metrics::frame_time_to_collision(ego, 3.0, std::span(&ped, 1), true), 1.7, 1e-9);
}

TEST(Metrics, DrivableAreaToleranceIs30cm) {
  const scene::Map map = road();
  const auto s = expert();
  // The ego centred so its right corners stick out 0.2 m (allowed) or 0.4 m (not) past the road.
  auto out_by = [](double d) { return [d](int k) { return frame(k, 1.0 * k, -1.75 + 1.1485 - d, 10.0); }; };
  EXPECT_EQ(*closed_loop_metrics(s, map, history(out_by(0.2))).metric("drivable_area_compliance").score, 1.0);
  EXPECT_EQ(*closed_loop_metrics(s, map, history(out_by(0.4))).metric("drivable_area_compliance").score, 0.0);
}

TEST(Metrics, DrivingDirectionOverOneSecond) {
  const scene::Map map = road();
  const auto s = expert();
  // Reversing at v for the whole run: backward progress over ~1 s is 10 v samples x 0.1 s.
  auto reversing = [](double v) { return [v](int k) { return frame(k, 100.0 - 0.1 * v * k, 0.0, -v); }; };
  EXPECT_EQ(*closed_loop_metrics(s, map, history(reversing(1.5))).metric("driving_direction_compliance").score, 1.0);
  EXPECT_EQ(*closed_loop_metrics(s, map, history(reversing(3.0))).metric("driving_direction_compliance").score, 0.5);
  EXPECT_EQ(*closed_loop_metrics(s, map, history(reversing(7.0))).metric("driving_direction_compliance").score, 0.0);
}

TEST(Metrics, MakingProgressAndComfort) {
  const scene::Map map = road();
  const auto s = expert();
  // Standing still while the expert drives 150 m: ratio 2/150 < 0.2.
  auto m = closed_loop_metrics(s, map, history([](int k) { return frame(k, 0.0, 0.0, 0.0); }));
  EXPECT_EQ(*m.metric("ego_is_making_progress").score, 0.0);
  EXPECT_NEAR(*m.metric("ego_progress_along_expert_route").score, 2.0 / 150.0, 1e-12);
  EXPECT_EQ(m.score, 0.0);
  // Accelerating at 3 m/s^2 exceeds the 2.40 m/s^2 bound: uncomfortable, the rest fine.
  m = closed_loop_metrics(s, map, history([](int k) {
    scene::Frame f = frame(k, 0.0, 0.0, 0.0);
    const double t = 0.1 * k;
    f.ego.rear_axle.x = 1.5 * t * t;
    f.ego.vx = 3.0 * t;
    f.ego.ax = 3.0;
    return f;
  }));
  EXPECT_EQ(*m.metric("ego_is_comfortable").score, 0.0);
  EXPECT_NEAR(m.metric("ego_lon_acceleration").statistic("max_ego_lon_acceleration"), 3.0, 1e-6);
}

TEST(Aggregation, MultipliersTimesTheWeightedAverage) {
  std::vector<MetricResult> ms{{"no_ego_at_fault_collisions", 0.5, {}},    {"drivable_area_compliance", 1.0, {}},
                               {"ego_is_making_progress", 1.0, {}},        {"driving_direction_compliance", 1.0, {}},
                               {"ego_progress_along_expert_route", 0.8, {}}, {"time_to_collision_within_bound", 0.0, {}},
                               {"speed_limit_compliance", 1.0, {}},        {"ego_is_comfortable", 1.0, {}},
                               {"ego_jerk", std::nullopt, {}}};
  EXPECT_NEAR(aggregate_scenario(sim::Challenge::ClosedLoopNonReactive, ms), 0.5 * (5 * 0.8 + 0 + 4 + 2) / 16.0, 1e-12);
  std::vector<MetricResult> ols{{"planner_expert_average_l2_error_within_bound", 0.5, {}},
                                {"planner_expert_final_l2_error_within_bound", 0.5, {}},
                                {"planner_expert_average_heading_error_within_bound", 1.0, {}},
                                {"planner_expert_final_heading_error_within_bound", 1.0, {}},
                                {"planner_miss_rate_within_bound", 1.0, {}}};
  EXPECT_NEAR(aggregate_scenario(sim::Challenge::OpenLoop, ols), (0.5 + 0.5 + 2 + 2) / 6.0, 1e-12);
}

TEST(OpenLoop, DisplacementAndHeadingErrorsFromCentres) {
  const scene::Map map = road();
  auto s = expert();
  for (int k = 0; k < 80; ++k) s.future.push_back(frame(151 + k, 151.0 + k, 0.0, 10.0));
  // Trajectories equal to the expert, or shifted 4 m sideways (ADE = FDE = 4 m, miss
  // thresholds 6/8/16 m not reached).
  auto plan = [&](double dy) {
    sim::SimulationHistory h;
    for (int k = 0; k < 150; ++k) {
      std::vector<sim::TrajectoryPoint> pts;
      for (int j = 0; j <= 16; ++j) pts.push_back({s.frames[0].timestamp_us + 100'000LL * (k + 5 * j), {1.0 * (k + 5 * j), dy, 0.0}});
      h.samples.push_back({k, s.frames[static_cast<size_t>(k)].ego, {}, {}, sim::Trajectory(pts)});
    }
    return h;
  };
  EXPECT_NEAR(open_loop_metrics(s, map, plan(0.0)).score, 1.0, 1e-12);
  const auto m = open_loop_metrics(s, map, plan(4.0));
  EXPECT_NEAR(*m.metric("planner_expert_average_l2_error_within_bound").score, 0.5, 1e-9);
  EXPECT_NEAR(*m.metric("planner_expert_final_l2_error_within_bound").score, 0.5, 1e-9);
  EXPECT_EQ(*m.metric("planner_miss_rate_within_bound").score, 1.0);
  EXPECT_NEAR(m.score, (0.5 + 0.5 + 2 + 2) / 6.0, 1e-9);
  EXPECT_EQ(open_loop_metrics(s, map, plan(7.0)).score, 0.0);  // 7 m > 6 m at 3 s on every frame
}

}  // namespace
}  // namespace hoplan::metrics
