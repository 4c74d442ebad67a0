// The gap check before a plan leaves its lane, in closed form on a straight lane along +x
// (3.5 m lanes: the next lane's centre 3.5 m to the side): a plan that moves a lane to the
// right meets a car closing from behind there, one alongside, and one close behind that is
// slow now; it does not meet a car in the other side's lane, ahead, far behind, or driving
// the other way, nor does a plan that stays in its lane.
#include <gtest/gtest.h>

#include <cmath>

#include "host/planners/lane_change_gap.h"
#include "host/scene/vehicle.h"
#include "tests/support/tracked_objects.h"

namespace hoplan::planners {
namespace {

using test::moving_car;

// One lane along +x from x = `start` to 400, its baseline on y = 0.
scene::Map straight_lane(double start = -100.0) {
  scene::MapData m;
  scene::Lane l;
  l.id = 1;
  l.roadblock_id = 2;
  l.baseline = {{start, 0.0}, {400.0, 0.0}};
  l.polygon = {{start, -1.75}, {400.0, -1.75}, {400.0, 1.75}, {start, 1.75}};
  m.lanes.push_back(l);
  return scene::Map(std::move(m));
}

// The ego at x = 50 on the lane's centre heading +x at `speed`; its plan, knots 0.5 s apart
// for 8 s, moving `shift` metres sideways (smoothly, over the first 4 s).
struct Road {
  scene::Map map = straight_lane();
  scene::Path lane{map, {1}};
  scene::Pose ego{50.0, 0.0, 0.0};
  double arc = 150.0;  // the ego's arc: the lane starts at x = -100
};

std::vector<solver::State> plan(double speed, double shift) {
  std::vector<solver::State> k;
  for (int i = 0; i <= 16; ++i) {
    const double u = std::min(1.0, i / 8.0), blend = u * u * (3.0 - 2.0 * u);
    k.push_back({speed * 0.5 * i, shift * blend, 0.0, speed});
  }
  return k;
}

std::optional<LaneChangeConflict> check(const Road& s, double speed, double shift, const std::vector<scene::TrackedObject>& objects) {
  return lane_change_conflict(s.lane, s.arc, s.ego, speed, plan(speed, shift), 0.5, objects);
}

const double kRear = scene::kPacifica.rear_length;

// Three 3.5 m lanes of one roadblock along +x (index 0 the left one, centre y = 3.5) and a
// lane of another roadblock beyond them (y = -7): the ego's corners say which lane it
// reaches into. The Pacifica is 2.297 m wide: centred in its lane a corner is 0.6 m from
// the line; 0.8 m off the centre one crosses it.
TEST(LaneChangeGap, TheStraddledSideIsTheNextLaneOfTheRoadblockACornerIsIn) {
  scene::MapData m;
  const double centres[4] = {3.5, 0.0, -3.5, -7.0};
  for (int i = 0; i < 4; ++i) {
    scene::Lane l;
    l.id = 10 + i;
    l.roadblock_id = i < 3 ? 2 : 3;
    l.lane_index = i < 3 ? i : 0;
    const double y = centres[i];
    l.baseline = {{-100.0, y}, {400.0, y}};
    l.polygon = {{-100.0, y - 1.75}, {400.0, y - 1.75}, {400.0, y + 1.75}, {-100.0, y + 1.75}};
    m.lanes.push_back(l);
  }
  const scene::Map map(std::move(m));
  EXPECT_EQ(straddled_side(map, 11, {50.0, 0.0, 0.0}), 0);   // centred in the middle lane
  EXPECT_EQ(straddled_side(map, 11, {50.0, 0.8, 0.0}), 1);   // across into the left lane
  EXPECT_EQ(straddled_side(map, 11, {50.0, -0.8, 0.0}), -1);  // into the right one
  EXPECT_EQ(straddled_side(map, 11, {50.0, 0.0, 0.4}), 1);   // turned: its front-left corner
  // From the right lane, a corner in the other roadblock's lane is not a next lane.
  EXPECT_EQ(straddled_side(map, 12, {50.0, -4.3, 0.0}), 0);
  EXPECT_EQ(straddled_side(map, 999, {50.0, 0.8, 0.0}), 0);  // not a lane (a connector)
}

TEST(LaneChangeGap, ACarClosingFromBehindInTheLaneEnteredIsInTheWay) {
  const Road s;
  // 30 m behind the rear axle in the right lane at 10 m/s; the ego at 2 m/s.
  const auto c = check(s, 2.0, -3.5, {moving_car(20.0, -3.5, 0.0, 10.0)});
  ASSERT_TRUE(c);
  EXPECT_EQ(c->object, 0u);
  EXPECT_EQ(c->side, -1);
  EXPECT_NEAR(c->gap, (50.0 - kRear) - (20.0 + 2.25), 1e-6);  // its front to the ego's rear bumper
  EXPECT_NEAR(c->closing, 8.0, 1e-9);
  EXPECT_FALSE(c->alongside);
  EXPECT_NE(describe(*c).find("behind in the lane to the right, closing at 8.0 m/s"), std::string::npos) << describe(*c);
}

TEST(LaneChangeGap, APlanThatKeepsItsLaneMeetsNothing) {
  const Road s;
  // Within the departure threshold (0.6 m) the plan stays in its lane.
  EXPECT_FALSE(check(s, 2.0, -0.5, {moving_car(20.0, -3.5, 0.0, 10.0)}));
  EXPECT_FALSE(check(s, 2.0, 0.0, {moving_car(45.0, -3.5, 0.0, 10.0)}));
}

TEST(LaneChangeGap, APlanThatStopsOrSteersBackFromWhereTheEgoIsEntersNoLane) {
  // The ego already 0.9 m right of its lane's centre: a plan that stops there (0.1 m on)
  // or steers back does not enter the next lane, whoever comes there.
  const Road s;
  const scene::Pose off{50.0, -0.9, 0.0};
  std::vector<solver::State> stop, back;
  for (int i = 0; i <= 16; ++i) {
    stop.push_back({std::min(0.1, 0.05 * i), -0.05 * std::min(i, 2), 0.0, 0.0});
    back.push_back({1.0 * i, 0.9 * std::min(1.0, i / 8.0), 0.0, 2.0});
  }
  const std::vector car{moving_car(20.0, -3.5, 0.0, 10.0)};
  EXPECT_FALSE(lane_change_conflict(s.lane, s.arc, off, 0.2, stop, 0.5, car));
  EXPECT_FALSE(lane_change_conflict(s.lane, s.arc, off, 2.0, back, 0.5, car));
  // Going on out from there does.
  EXPECT_TRUE(lane_change_conflict(s.lane, s.arc, off, 2.0, plan(2.0, -2.6), 0.5, car));
}

TEST(LaneChangeGap, OnlyTheLaneOnTheSideEnteredCounts) {
  const Road s;
  EXPECT_FALSE(check(s, 2.0, -3.5, {moving_car(20.0, 3.5, 0.0, 10.0)}));  // the left lane
  EXPECT_FALSE(check(s, 2.0, -3.5, {moving_car(20.0, 0.0, 0.0, 10.0)}));  // the ego's own follower
  const auto left = check(s, 2.0, 3.5, {moving_car(20.0, 3.5, 0.0, 10.0)});
  ASSERT_TRUE(left);
  EXPECT_EQ(left->side, 1);
}

TEST(LaneChangeGap, AlongsideIsInTheWayWhateverItsSpeed) {
  const Road s;
  const auto c = check(s, 8.0, -3.5, {moving_car(50.0, -3.5, 0.0, 2.0)});
  ASSERT_TRUE(c);
  EXPECT_TRUE(c->alongside);
  EXPECT_NE(describe(*c).find("alongside in the lane to the right"), std::string::npos);
}

TEST(LaneChangeGap, AheadFarBehindOrTheOtherWayIsNot) {
  const Road s;
  // Its rear beyond the ego's front bumper: the rules that look ahead see it.
  EXPECT_FALSE(check(s, 2.0, -3.5, {moving_car(50.0 + scene::kPacifica.front_length + 2.26, -3.5, 0.0, 10.0)}));
  // 80 m behind and closing at 1 m/s: 80 s away (the bound at 9 m/s is 20 / 9 + 3 s).
  EXPECT_FALSE(check(s, 9.0, -3.5, {moving_car(50.0 - kRear - 80.0 - 2.25, -3.5, 0.0, 10.0)}));
  // Driving the other way in that lane.
  EXPECT_FALSE(check(s, 2.0, -3.5, {moving_car(20.0, -3.5, M_PI, 10.0)}));
  // A pedestrian there is not a vehicle in the lane.
  EXPECT_FALSE(check(s, 2.0, -3.5, {moving_car(40.0, -3.5, 0.0, 1.0, scene::ObjectType::Pedestrian)}));
}

TEST(LaneChangeGap, CloseBehindCountsEvenWhenSlowNow) {
  const Road s;
  // 10 m behind the rear bumper, standing: starting off, it is there before the ego is across.
  const double x = 50.0 - kRear - 10.0 - 2.25;
  const auto c = check(s, 2.0, -3.5, {moving_car(x, -3.5, 0.0, 0.0)});
  ASSERT_TRUE(c);
  EXPECT_NEAR(c->gap, 10.0, 1e-6);
  // 20 m behind and standing: not.
  EXPECT_FALSE(check(s, 2.0, -3.5, {moving_car(x - 10.0, -3.5, 0.0, 0.0)}));
}

TEST(LaneChangeGap, ACarBehindWhereTheEgosLaneStartsIsSeen) {
  // The ego's lane path starts 5 m behind its rear axle (its element's start); the car is
  // 30 m behind it, on the start's tangent continued back.
  const scene::Map map = straight_lane(45.0);
  const scene::Path lane(map, {1});
  const scene::Pose ego{50.0, 0.0, 0.0};
  const auto c = lane_change_conflict(lane, 5.0, ego, 2.0, plan(2.0, -3.5), 0.5, std::vector{moving_car(20.0, -3.5, 0.0, 10.0)});
  ASSERT_TRUE(c);
  EXPECT_NEAR(c->gap, (50.0 - kRear) - (20.0 + 2.25), 1e-6);
}

TEST(LaneChangeGap, TheTimeAskedIsTheCrossingsAndAMarginAtMostTheBound) {
  const LaneChangeGapRule rule;  // 20 m of crossing, 3 s of margin, at most 15 s
  EXPECT_DOUBLE_EQ(gap_time_at(rule, 10.0), 5.0);
  EXPECT_DOUBLE_EQ(gap_time_at(rule, 4.0), 8.0);
  EXPECT_DOUBLE_EQ(gap_time_at(rule, 1.0), 15.0);
  EXPECT_DOUBLE_EQ(gap_time_at(rule, 0.0), 15.0);
}

TEST(LaneChangeGap, AFastEgoCrossesAheadOfACarThatASlowOneCannot) {
  const Road s;
  // 40 m behind the rear bumper, closing at 5 m/s: 8 s away. An ego at 10 m/s is across
  // in 2 s (asked 5 s); one at 2 m/s takes 10 s (asked 13 s).
  const double x = 50.0 - kRear - 40.0 - 2.25;
  EXPECT_FALSE(check(s, 10.0, -3.5, {moving_car(x, -3.5, 0.0, 15.0)}));
  const auto c = check(s, 2.0, -3.5, {moving_car(x, -3.5, 0.0, 7.0)});
  ASSERT_TRUE(c);
  EXPECT_NEAR(c->gap, 40.0, 1e-6);
  EXPECT_NEAR(c->closing, 5.0, 1e-9);
}

TEST(LaneChangeGap, TheDepartureSideIsTheFarthestKnots) {
  const Road s;
  EXPECT_EQ(lane_departure(s.lane, s.arc, s.ego, plan(2.0, -3.5), 0.5), -1);
  EXPECT_EQ(lane_departure(s.lane, s.arc, s.ego, plan(2.0, 3.5), 0.5), 1);
  EXPECT_EQ(lane_departure(s.lane, s.arc, s.ego, plan(2.0, 0.5), 0.5), 0);   // inside the 0.6 m
  EXPECT_EQ(lane_departure(s.lane, s.arc, s.ego, plan(2.0, -0.7), 0.5), -1);  // just beyond it
}

TEST(LaneChangeGap, ARefusalHoldsForItsSideAndTime) {
  const LaneChangeGapRule rule;  // 3 s
  const LaneRefusal last{10'000'000, -1};
  EXPECT_TRUE(refusal_holds(last, -1, 10'000'000, rule));
  EXPECT_TRUE(refusal_holds(last, -1, 12'900'000, rule));
  EXPECT_FALSE(refusal_holds(last, -1, 13'000'000, rule));  // 3 s on: over
  EXPECT_FALSE(refusal_holds(last, 1, 11'000'000, rule));   // the other side
  EXPECT_FALSE(refusal_holds(last, 0, 11'000'000, rule));   // a plan keeping its lane
  EXPECT_FALSE(refusal_holds(LaneRefusal{}, -1, 1'000'000, rule));  // none yet
  EXPECT_FALSE(refusal_holds(last, -1, 9'000'000, rule));   // a clock that went back (a new scenario)
}

TEST(LaneChangeGap, TheNearestInTimeIsNamed) {
  const Road s;
  const auto c = check(s, 2.0, -3.5, {moving_car(0.0, -3.5, 0.0, 10.0), moving_car(30.0, -3.5, 0.0, 10.0)});
  ASSERT_TRUE(c);
  EXPECT_EQ(c->object, 1u);
}

}  // namespace
}  // namespace hoplan::planners
