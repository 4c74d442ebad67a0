// The speed choice: on a free road the plan stays as it came; a car crossing the plan's
// path is let through by a slower candidate; a car that every candidate meets leaves the
// plan (and the stop check after it) in charge; what lies behind the ego does not count.
#include <gtest/gtest.h>

#include <cmath>

#include "host/planners/hoplan_planner.h"
#include "host/planners/speed_choice.h"
#include "tests/support/tracked_objects.h"

namespace hoplan::planners {
namespace {

// A straight plan east at `speed`, knots 0.5 s apart, in the ego frame.
solver::Trajectory straight_plan(double speed, int n = 16) {
  solver::Trajectory t;
  for (int i = 0; i <= n; ++i) t.states.push_back({speed * 0.5 * i, 0.0, 0.0, speed});
  for (int i = 0; i < n; ++i) t.controls.emplace_back(0.0, 0.0);
  return t;
}

using test::moving_car;

const scene::Pose kEgo{0.0, 0.0, 0.0};

SpeedChoice choose(const solver::Trajectory& plan, const std::vector<scene::TrackedObject>& objects, std::size_t previous = 0) {
  drive::IdmParameters idm;
  const auto lead = lead_on_plan(kEgo, plan.states, objects);  // as the planner passes it
  return choose_speed(plan, kEgo, 0.0, objects, lead ? &*lead : nullptr, idm, 10.0, 0.5, 3.0, {}, {previous});
}

TEST(SpeedChoice, FreeRoadKeepsThePlan) {
  const auto plan = straight_plan(10.0);
  const SpeedChoice c = choose(plan, {});
  ASSERT_EQ(c.chosen, 0u);
  const SpeedCandidate& p = c.candidates.front();
  EXPECT_EQ(p.name, "plan");
  EXPECT_FALSE(p.contact);
  EXPECT_TRUE(p.ttc_ok);
  EXPECT_TRUE(p.comfortable);
  EXPECT_DOUBLE_EQ(p.progress, 40.0);  // 10 m/s for the 4 s horizon
  EXPECT_DOUBLE_EQ(p.score, 1.0);
  // The plan and the five IDM targets; none is ahead of the plan.
  ASSERT_EQ(c.candidates.size(), 6u);
  for (const auto& k : c.candidates) EXPECT_LE(k.progress, 40.0 + 1e-9) << k.name;
  EXPECT_EQ(c.candidates[1].name, "idm 1.0");
  EXPECT_EQ(c.candidates.back().name, "idm 0.2");
}

// The step before's choice holds unless beaten by the margin: on the free road the IDM
// towards the full speed bound (10 m/s, the plan's speed) scores the plan's 1.0 and stays;
// the IDM towards 2 m/s gives way to the plan, which goes much further.
TEST(SpeedChoice, KeepsTheStepBeforesChoiceUnlessClearlyBeaten) {
  const auto plan = straight_plan(10.0);
  const SpeedChoice held = choose(plan, {}, 1);
  EXPECT_EQ(held.chosen, 1u);
  EXPECT_DOUBLE_EQ(held.candidates[1].score, 1.0);
  const SpeedChoice left = choose(plan, {}, 5);
  EXPECT_LT(left.candidates[5].score, 1.0 - 0.05);
  EXPECT_EQ(left.chosen, 0u);
}

// Closed form: a car heading north at 5 m/s from (30, -14) reaches the plan's lane (its
// box's y from -1.5 m) at 2.5 s, when the plan's grown box reaches x = 25 + 4.55 > 29.1,
// the car's near side: contact, score 0. The IDM towards 2 m/s (braking at 3 m/s^2 after
// a 1 s jerk ramp) is ~20 m on at 2.8 s and ~21.5 m at 3.5 s, when the car has left the
// lane (y > 2.25 + 1.35): it lets the car pass.
TEST(SpeedChoice, YieldsToACarCrossingThePath) {
  const auto plan = straight_plan(10.0);
  const SpeedChoice c = choose(plan, {moving_car(30.0, -14.0, M_PI / 2, 5.0)});
  EXPECT_TRUE(c.candidates.front().contact);
  EXPECT_EQ(c.candidates.front().score, 0.0);
  ASSERT_NE(c.chosen, 0u);
  const SpeedCandidate& best = c.candidates[c.chosen];
  EXPECT_FALSE(best.contact) << best.name;
  EXPECT_LT(best.progress, 40.0);
  EXPECT_GT(best.score, 0.5);
}

// A car coming head-on in the ego's lane at 15 m/s from 25 m meets every candidate within
// 1 s: nothing to choose, the plan stays for the stop check.
TEST(SpeedChoice, WhenEveryCandidateMeetsItThePlanStays) {
  const SpeedChoice c = choose(straight_plan(10.0), {moving_car(25.0, 0.0, M_PI, 15.0)});
  EXPECT_EQ(c.chosen, 0u);
  for (const auto& k : c.candidates) EXPECT_TRUE(k.contact) << k.name;
}

// A faster car closing from behind, and one already touching the ego, do not count.
TEST(SpeedChoice, WhatIsBehindOrAlreadyTouchingDoesNotCount) {
  const SpeedChoice c = choose(straight_plan(10.0), {moving_car(-10.0, 0.0, 0.0, 20.0), moving_car(1.5, 1.8, 0.0, 10.0)});
  EXPECT_EQ(c.chosen, 0u);
  EXPECT_FALSE(c.candidates.front().contact);
  EXPECT_DOUBLE_EQ(c.candidates.front().score, 1.0);
}

// Time to collision: a stopped car 30 m ahead is met by the plan at 10 m/s (contact), and
// the candidates that follow it with the IDM stop short of it.
TEST(SpeedChoice, FollowsAStoppedCarAheadInsteadOfMeetingIt) {
  const SpeedChoice c = choose(straight_plan(10.0), {moving_car(30.0, 0.0, 0.0, 0.0)});
  EXPECT_TRUE(c.candidates.front().contact);
  ASSERT_NE(c.chosen, 0u);
  EXPECT_FALSE(c.candidates[c.chosen].contact);
}

// Closed form: moved 1 m left with a 2 s smoothstep, knot k (0.5 s apart) of an eastbound
// plan is at y = smoothstep(k / 4): 0, 0.15625, 0.5, 0.84375, then 1; x, speeds unchanged.
TEST(SpeedChoice, ShiftedSidewaysBlendsTheOffsetIn) {
  const auto plan = straight_plan(10.0);
  const auto moved = shifted_sideways(plan, 1.0, 0.5, 2.0);
  ASSERT_EQ(moved.states.size(), plan.states.size());
  const double y[] = {0.0, 0.15625, 0.5, 0.84375, 1.0, 1.0};
  for (std::size_t k = 0; k < 6; ++k) {
    EXPECT_NEAR(moved.states[k].y, y[k], 1e-12) << k;
    EXPECT_DOUBLE_EQ(moved.states[k].x, plan.states[k].x) << k;
    EXPECT_DOUBLE_EQ(moved.states[k].speed, 10.0) << k;
  }
  EXPECT_NEAR(moved.states[2].heading, std::atan2(0.5 - 0.15625, 5.0), 1e-12);
  EXPECT_NEAR(moved.states.back().heading, 0.0, 1e-12);
  EXPECT_THROW(shifted_sideways(plan, 1.0, 0.5, 0.0), std::invalid_argument);
}

// A stopped car 30 m ahead whose right side is 1.3 m left of the plan's centreline (its
// centre at y = 2.2): the plan's grown box (1.35 m each side) meets it, and so the plan has
// a contact. The IDM candidates stop behind it (a lead: within the half widths + 0.3 m);
// 0.5 m to the right passes it (its box then reaches y = 0.85 < 1.3) at full speed and wins,
// 0.01 below a free road's 1.0 for the nudge. With the right side off the road, the left
// offsets meet the car and the IDM's stop behind it is chosen.
TEST(SpeedChoice, NudgesPastAParkedCarALittleIntoTheLane) {
  const auto plan = straight_plan(10.0);
  const std::vector<scene::TrackedObject> parked{moving_car(30.0, 2.2, 0.0, 0.0)};
  const auto lead = lead_on_plan(kEgo, plan.states, parked);
  ASSERT_TRUE(lead);
  drive::IdmParameters idm;
  const PathOnRoad anywhere = [](const solver::Trajectory&) { return true; };
  const SpeedChoice c = choose_speed(plan, kEgo, 0.0, parked, &*lead, idm, 10.0, 0.5, 3.0, {}, {}, anywhere);
  EXPECT_TRUE(c.candidates.front().contact);
  ASSERT_EQ(c.candidates.size(), 10u);  // the plan, 5 IDM targets, 4 offsets
  const SpeedCandidate& best = c.candidates[c.chosen];
  EXPECT_EQ(best.name, "offset -0.5");
  EXPECT_DOUBLE_EQ(best.offset, -0.5);
  EXPECT_FALSE(best.contact);
  EXPECT_NEAR(best.score, 0.99, 1e-12);
  EXPECT_TRUE(c.candidates[7].contact) << c.candidates[7].name;  // +0.5: into the car

  const PathOnRoad left_only = [](const solver::Trajectory& t) { return t.states.back().y > 0.0; };
  const SpeedChoice kerb = choose_speed(plan, kEgo, 0.0, parked, &*lead, idm, 10.0, 0.5, 3.0, {}, {}, left_only);
  ASSERT_EQ(kerb.candidates.size(), 8u);  // the right offsets are off the road
  const SpeedCandidate& stop = kerb.candidates[kerb.chosen];
  EXPECT_EQ(stop.offset, 0.0) << stop.name;
  EXPECT_FALSE(stop.contact) << stop.name;
  EXPECT_LT(stop.progress, 30.0);

  // The nudge holds while the plan still meets the car; on a free road no offset is even
  // tried, and the plan takes over.
  const SpeedChoice held = choose_speed(plan, kEgo, 0.0, parked, &*lead, idm, 10.0, 0.5, 3.0, {}, {0, -1.0}, anywhere);
  EXPECT_EQ(held.candidates[held.chosen].offset, -1.0);
  const SpeedChoice free = choose_speed(plan, kEgo, 0.0, {}, nullptr, idm, 10.0, 0.5, 3.0, {}, {0, -0.5}, anywhere);
  EXPECT_EQ(free.candidates.size(), 6u);
  EXPECT_EQ(free.chosen, 0u);
  // Within the caller's hold time the nudge stays on the free road too (0.99 against the
  // plan's 1.0, inside the switch margin).
  const SpeedChoice kept = choose_speed(plan, kEgo, 0.0, {}, nullptr, idm, 10.0, 0.5, 3.0, {}, {0, -0.5, true}, anywhere);
  EXPECT_EQ(kept.candidates.size(), 10u);
  EXPECT_EQ(kept.candidates[kept.chosen].offset, -0.5);
}

TEST(SpeedChoice, RejectsAPlanWithoutKnots) {
  solver::Trajectory one;
  one.states.push_back({0.0, 0.0, 0.0, 5.0});
  EXPECT_THROW(choose(one, {}), std::invalid_argument);
}

}  // namespace
}  // namespace hoplan::planners
