// The TwoStageController: closed-form tracking on straight references, the stopping
// controller, the bicycle model's lags and kinematics.
#include <gtest/gtest.h>

#include <cmath>

#include "host/sim/controller.h"

namespace hoplan::sim {
namespace {

Trajectory straight(std::int64_t t0, double x0, double y, double v, double seconds) {
  std::vector<TrajectoryPoint> pts;
  for (int k = 0; k <= static_cast<int>(seconds * 2); ++k) pts.push_back({t0 + k * 500'000, {x0 + v * 0.5 * k, y, 0.0}});
  return Trajectory(pts);
}

scene::EgoState ego_at(std::int64_t t, double x, double y, double v) {
  scene::EgoState e;
  e.timestamp_us = t;
  e.rear_axle = {x, y, 0.0};
  e.vx = v;
  return e;
}

TEST(Trajectory, InterpolatesPositionsAndHeadingsAndRejectsBadInput) {
  const Trajectory t(std::vector<TrajectoryPoint>{{0, {0.0, 0.0, 3.0}}, {1'000'000, {10.0, 2.0, -3.0}}});
  const scene::Pose mid = t.at(500'000);
  EXPECT_DOUBLE_EQ(mid.x, 5.0);
  EXPECT_DOUBLE_EQ(mid.y, 1.0);
  // 3 -> -3 rad is a short turn through pi, not through 0.
  EXPECT_NEAR(std::abs(mid.heading), M_PI, 1e-9);
  EXPECT_THROW(t.at(1'000'001), std::out_of_range);
  using Pts = std::vector<TrajectoryPoint>;
  EXPECT_THROW(Trajectory(Pts{{0, {0, 0, 0}}}), std::invalid_argument);
  EXPECT_THROW(Trajectory(Pts{{0, {0, 0, 0}}, {0, {1, 0, 0}}}), std::invalid_argument);
  EXPECT_THROW(Trajectory(Pts{{0, {0, 0, 0}}, {1, {NAN, 0, 0}}}), std::invalid_argument);
}

TEST(Tracker, FitsTheVelocityOfAConstantSpeedReference) {
  std::vector<scene::Pose> poses;
  for (int k = 0; k <= 80; ++k) poses.push_back({1.2 * k, 0.0, 0.0});  // 12 m/s at 0.1 s
  const FittedProfiles f = fit_profiles(poses, 0.1, 1e-4, 1e-2);
  for (double v : f.velocity) EXPECT_NEAR(v, 12.0, 1e-6);
  for (double a : f.acceleration) EXPECT_NEAR(a, 0.0, 1e-5);
  for (double k : f.curvature) EXPECT_NEAR(k, 0.0, 1e-9);
}

TEST(Tracker, ACarTrackingItsOwnSpeedLandsSpeedTimesTimeOn) {
  // 10 m/s on a 10 m/s straight reference: no acceleration, no steering, 20 m in 2 s.
  scene::EgoState e = ego_at(0, 0.0, 0.0, 10.0);
  for (int k = 0; k < 20; ++k) {
    const Trajectory ref = straight(e.timestamp_us, e.rear_axle.x, 0.0, 10.0, 8.0);
    const Command c = lqr_track(e, e.timestamp_us, ref);
    EXPECT_NEAR(c.acceleration, 0.0, 1e-6);
    EXPECT_NEAR(c.steering_rate, 0.0, 1e-9);
    e = propagate(e, c, e.timestamp_us + 100'000);
  }
  EXPECT_NEAR(e.rear_axle.x, 20.0, 1e-5);
  EXPECT_NEAR(e.rear_axle.y, 0.0, 1e-12);
}

TEST(Tracker, SteersBackTowardsTheReferenceAndSpeedsUpToIt) {
  const scene::EgoState e = ego_at(0, 0.0, 0.5, 8.0);  // 0.5 m left of a 10 m/s line
  const Command c = lqr_track(e, 0, straight(0, 0.0, 0.0, 10.0, 8.0));
  EXPECT_LT(c.steering_rate, 0.0);  // right
  EXPECT_GT(c.acceleration, 0.0);
  // The longitudinal law: a = Q B (v_ref - v0) / (Q B^2 + R) with B = 1 s.
  EXPECT_NEAR(c.acceleration, 10.0 * (10.0 - 8.0) / 11.0, 0.05);
}

TEST(Tracker, StopsWithTheProportionalController) {
  const scene::EgoState e = ego_at(0, 0.0, 0.0, 0.1);
  std::vector<TrajectoryPoint> pts;
  for (int k = 0; k <= 16; ++k) pts.push_back({k * 500'000, {0.0, 0.0, 0.0}});
  const Command c = lqr_track(e, 0, Trajectory(pts));
  EXPECT_NEAR(c.acceleration, -0.5 * 0.1, 1e-9);
  EXPECT_EQ(c.steering_rate, 0.0);
}

TEST(Bicycle, CommandLagsAndKinematics) {
  scene::EgoState e = ego_at(0, 0.0, 0.0, 5.0);
  const scene::EgoState n = propagate(e, {3.0, 0.0}, 100'000);
  EXPECT_NEAR(n.ax, 3.0 / 3.0, 1e-12);         // dt / (dt + 0.2) = 1/3 of the step
  EXPECT_NEAR(n.vx, 5.0 + 0.1 * 1.0, 1e-12);   // Euler on the filtered acceleration
  EXPECT_NEAR(n.rear_axle.x, 0.5, 1e-12);      // position from the old speed
  // A steering-rate command: 2/3 of the ideal angle change after one 0.1 s step.
  const scene::EgoState s = propagate(e, {0.0, 0.3}, 100'000);
  EXPECT_NEAR(s.steering_angle, 0.03 * 2.0 / 3.0, 1e-12);
  EXPECT_NEAR(s.yaw_rate, 5.0 * std::tan(s.steering_angle) / scene::kPacifica.wheel_base, 1e-12);
  EXPECT_NEAR(s.yaw_acceleration, s.yaw_rate / 0.1, 1e-9);
  // The steering angle is clipped at pi / 3.
  e.steering_angle = 1.04;
  EXPECT_LE(propagate(e, {0.0, 10.0}, 100'000).steering_angle, M_PI / 3 + 1e-12);
  EXPECT_THROW(propagate(e, {0.0, 0.0}, 0), std::invalid_argument);
}

TEST(Tracker, ARollOutIsTheTrackerAndTheBicycleModelStepByStep) {
  // roll_out fits the reference once; stepping lqr_track (which fits it every call) and
  // propagate by hand must give the same states to the bit. A plan that brakes from 8 m/s
  // to a stop in 20 m, the ego starting 0.3 m beside it at 7 m/s.
  std::vector<TrajectoryPoint> pts;
  for (int k = 0; k <= 16; ++k) {
    const double t = std::min(0.5 * k, 5.0);
    pts.push_back({k * 500'000, {8.0 * t - 0.8 * t * t, 0.0, 0.0}});
  }
  const Trajectory plan(pts);
  scene::EgoState e = ego_at(0, 0.0, 0.3, 7.0);
  const std::vector<scene::EgoState> rolled = roll_out(e, plan, 40);
  ASSERT_EQ(rolled.size(), 40u);
  for (const scene::EgoState& r : rolled) {
    e = propagate(e, lqr_track(e, e.timestamp_us, plan), e.timestamp_us + 100'000);
    EXPECT_EQ(r.timestamp_us, e.timestamp_us);
    EXPECT_EQ(r.rear_axle.x, e.rear_axle.x);
    EXPECT_EQ(r.rear_axle.y, e.rear_axle.y);
    EXPECT_EQ(r.vx, e.vx);
    EXPECT_EQ(r.steering_angle, e.steering_angle);
  }
  // It ends with the trajectory: from 7.5 s a step starts at each of 7.5 ... 8.0 s, the
  // trajectory's end, and none after.
  scene::EgoState late = ego_at(7'500'000, 20.0, 0.0, 0.0);
  EXPECT_EQ(roll_out(late, plan, 40).size(), 6u);
}

TEST(Tracker, ARolledOutStopRunsPastThePlansStop) {
  // The tracker's longitudinal law a = 10/11 (v_ref(t + 1 s) - v) and the 0.2 s command lag
  // brake later than a plan that stops at 2.5 m/s^2, and below 0.2 m/s the proportional
  // stop (a = -0.5 v) leaves a tail: the ego goes on past the plan's stop and is still
  // above nuPlan's stopped speed (0.05 m/s) a second after the plan has stopped.
  const double v0 = 5.0, decel = 2.5, t_stop = v0 / decel;  // the plan stops 5 m on, at 2 s
  std::vector<TrajectoryPoint> pts;
  for (int k = 0; k <= 16; ++k) {
    const double t = std::min(0.5 * k, t_stop);
    pts.push_back({k * 500'000, {v0 * t - 0.5 * decel * t * t, 0.0, 0.0}});
  }
  const std::vector<scene::EgoState> rolled = roll_out(ego_at(0, 0.0, 0.0, v0), Trajectory(pts), 40);
  EXPECT_GT(rolled.back().rear_axle.x, 5.0);
  EXPECT_GT(rolled[29].vx, 0.05);  // at 3 s
}

}  // namespace
}  // namespace hoplan::sim
