#pragma once
// The gap check before a plan leaves its lane: a plan whose path moves out of the ego's
// lane enters the next one, where a vehicle coming up from behind does not brake for it
// (in a replayed log it cannot), and a strike on the ego's side while it is across two
// lanes is at fault in nuPlan. None of the rules ahead of it sees that car: they skip what
// is behind the ego, because braking does not avoid it. Keeping the lane does.
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "host/scene/map.h"
#include "host/scene/path.h"
#include "host/scene/scenario.h"
#include "host/solver/problem.h"

namespace hoplan::planners {

struct LaneChangeGapRule {
  // The plan leaves its lane when a knot's rear axle lies this far from the lane's centre:
  // with a 3.5 m lane and the 2.3 m wide ego, its side then crosses the lane line.
  double departure = 0.6;  // m
  // ... and lies this much farther out than the ego does now: a plan that stops, or steers
  // back, from where the ego already is (turned a little off its lane) enters no lane.
  double outward = 0.3;  // m
  double knots_horizon = 8.0;  // s of the plan looked at
  // A vehicle in the lane entered: its centre this far to that side of the ego's lane's
  // centre (the next lane's, not the ego's own follower), heading along it.
  double min_lateral = 1.5, max_lateral = 5.5, max_heading = 0.8;  // m, m, rad
  // It is in the way if alongside (its front beyond the ego's rear bumper less min_gap),
  // or behind and closing so that it reaches the ego's rear bumper within gap_time,
  // or within near_behind whatever its speed now (a car behind that is slow now is often
  // one starting off: its constant-velocity guess says it never comes).
  double min_gap = 3.0;       // m
  // The time asked of a closing car: the time the ego takes to cross into the lane (about
  // crossing_distance of arc) and a margin, at most gap_time: a slow ego takes ~10 s to
  // cross, one at 8 m/s under 3 s, and asking it for 15 s refuses every gap in traffic.
  double gap_time = 15.0;            // s
  double crossing_distance = 20.0;   // m
  double gap_margin = 3.0;           // s
  double near_behind = 15.0;  // m
  double look_behind = 100.0;  // m
  // Once refused, a plan leaving to the same side is refused for this long whoever is
  // there: the car that was in the way drops out of the check as it passes or slows, and a
  // plan let go between refusals leaves the ego across the line where it comes by.
  double hold = 3.0;  // s
  // A slow ego already across the line (a corner in the next lane of its roadblock) with a
  // vehicle in that lane alongside or reaching it within straddle_time stops there: a
  // strike on the side of a moving ego across two lanes is at fault, on a stopped ego never,
  // and below ~3 m/s steering back takes longer than the car takes to come.
  // Only for a vehicle faster than the ego by straddle_closing: one that keeps pace behind
  // or beside it is yielding (CLS-R's IDM agents do), and waiting for it to pass never ends.
  double straddle_speed = 3.0;    // m/s
  double straddle_time = 5.0;     // s
  double straddle_closing = 1.0;  // m/s
};

// The time a vehicle closing from behind must be away for a plan to leave the lane, at the
// ego's speed (m/s).
double gap_time_at(const LaneChangeGapRule& rule, double ego_speed);

struct LaneChangeConflict {
  std::size_t object = 0;  // index into the objects
  int side = 0;            // +1 the plan leaves to the left, -1 to the right
  double gap = 0.0;        // m from its front to the ego's rear bumper (< 0: alongside)
  double closing = 0.0;    // m/s, its speed along the lane less the ego's
  bool alongside = false;  // within min_gap of the ego's rear bumper or beyond it
};

// The side (+1 left, -1 right) to which the plan (knots in the ego frame of `ego`, dt
// apart) leaves `lane`, the ego at `ego_arc` on it; 0 when it keeps the lane.
int lane_departure(const scene::Path& lane, double ego_arc, const scene::Pose& ego, const std::vector<solver::State>& knots, double dt,
                   const LaneChangeGapRule& rule = {});

// The vehicle in the lane to `side` of `lane` (the ego at `ego_arc` on it) that a plan
// leaving to that side would cut in front of: alongside, close behind or closing in; the
// nearest in time if several. nullopt for side 0 or a free gap.
std::optional<LaneChangeConflict> vehicle_in_the_way(const scene::Path& lane, double ego_arc, double ego_speed, int side,
                                                     std::span<const scene::TrackedObject> objects, const LaneChangeGapRule& rule = {});

// The vehicle that the plan (knots in the ego frame of `ego`, dt apart) would cut in front
// of, when the plan leaves `lane` (the ego at `ego_arc` on it) to one side: vehicle_in_the_way
// at lane_departure's side.
std::optional<LaneChangeConflict> lane_change_conflict(const scene::Path& lane, double ego_arc, const scene::Pose& ego, double ego_speed,
                                                       const std::vector<solver::State>& knots, double dt,
                                                       std::span<const scene::TrackedObject> objects, const LaneChangeGapRule& rule = {});

// The side (+1 left, -1 right) of lane `lane_id` into which the ego's footprint reaches: a
// corner inside another lane of the same roadblock. 0 when every corner is in the lane or
// off the lanes, or `lane_id` is not a lane (a connector: no next lane to speak of).
int straddled_side(const scene::Map& map, scene::MapId lane_id, const scene::Pose& ego);

// The last refusal (its time and side) and whether it still holds for a plan that leaves to
// `side` (0: none) at `now_us`: rule.hold seconds after it, to the same side.
struct LaneRefusal {
  std::int64_t time_us = 0;
  int side = 0;  // 0: none yet
};
bool refusal_holds(const LaneRefusal& last, int side, std::int64_t now_us, const LaneChangeGapRule& rule = {});

// "a vehicle 35 m behind in the lane to the right, closing at 9.1 m/s" for the step record.
std::string describe(const LaneChangeConflict& c);

}  // namespace hoplan::planners
