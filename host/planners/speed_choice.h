#pragma once
// Speed choice: hoplan's one path (the network's, the solver's, the rules') driven at a few
// speeds, each scored against the tracked agents moved at constant velocity with the
// criteria nuPlan scores a run by (PDM-Closed's idea, applied to the speed along one path
// instead of to a set of paths). An at-fault contact zeroes a candidate; progress, time to
// collision and comfort weigh the rest; the best is driven. It is what yields to a car
// crossing the path (the fast candidates meet it, a slower one lets it pass) and keeps a
// time-to-collision margin behind a lead, where a stop check only stops.
#include <cmath>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "host/drive/route_path.h"
#include "host/scene/scenario.h"
#include "host/solver/problem.h"

namespace hoplan::planners {

struct PathLead;

struct SpeedChoiceConfig {
  // The candidates besides the plan itself: the IDM along the plan's path towards these
  // fractions of the speed bound, behind the lead if there is one, never ahead of the plan
  // (follow_lead). No stop: when all of them meet something, the stop check after the
  // choice stops short of it (a stop chosen here stopped at once, however far the contact).
  std::vector<double> fractions{1.0, 0.8, 0.6, 0.4, 0.2};
  // Another candidate than the step before's must score this much more to be chosen:
  // switching speeds from step to step is what fails nuPlan's comfort.
  double switch_margin = 0.05;
  double horizon = 4.0;     // s scored (constant velocity is a guess beyond)
  double sample = 0.1;      // s between scored poses
  // The contact box: the ego's footprint grown this much ahead and each side (the object
  // check's margins, so that a chosen candidate also passes that check).
  double front = 0.5, side = 0.2;
  double ttc_bound = 0.95;  // s: nuPlan's least acceptable time to collision
  // nuPlan's comfort bounds on the longitudinal acceleration, m/s^2.
  double min_accel = -4.05, max_accel = 2.4;
  // Sideways candidates: the plan's path moved this many metres left (+) or right (-),
  // blended in over `offset_blend` seconds, at the plan's speeds. They join only when the
  // plan itself has a contact (a car alongside that braking does not shake off, a parked
  // car a little into the lane): a plan that only trails a lead too closely is not steered
  // round it. Each costs offset_cost per metre of offset, so that the plan wins ties and the
  // smaller nudge wins over the larger. Empty: speeds only.
  std::vector<double> offsets{-0.5, 0.5, -1.0, 1.0};
  double offset_blend = 2.0;  // s
  double offset_cost = 0.02;  // score per metre
  // A nudge holds this long after the plan last met something, while it stays clear: the
  // constant-velocity guess flickers (a car alongside on a curve is met at one step and
  // not at the next), and a nudge dropped at once drifts back into it.
  double offset_hold = 2.0;  // s
};

struct SpeedCandidate {
  std::string name;  // "plan", "idm 0.6", "offset -0.5"
  solver::Trajectory plan;
  double offset = 0.0;  // metres sideways (left +); 0 for the plan and the IDM candidates
  bool contact = false, ttc_ok = true, comfortable = true;
  double progress = 0.0;  // metres in the horizon
  double score = 0.0;     // in [0, 1]
};

struct SpeedChoice {
  std::vector<SpeedCandidate> candidates;  // [0] is the plan as it came
  std::size_t chosen = 0;
};

// Whether a candidate's path stays on the road (the planner's map check); the sideways
// candidates are asked, the others follow the plan's own path.
using PathOnRoad = std::function<bool(const solver::Trajectory&)>;

// What was chosen at the step before (all defaults: no step before).
struct PreviousChoice {
  std::size_t index = 0;  // the candidate chosen
  double offset = 0.0;    // its sideways offset; 0: none
  // Whether a nudge still holds: the caller's config.offset_hold since the plan last met
  // something has not run out.
  bool hold_offset = false;
};

// The candidates for `plan` and the best of them (ties keep the earlier: the plan first;
// `previous.index` is kept unless another beats it by config.switch_margin; a sideways
// one, named by `previous.offset` when that is not 0, only while the plan still scores
// below it or `previous.hold_offset`). When
// every candidate has a contact the plan stays chosen, for the stop check after it.
// Candidates are the plan, the IDM fractions in order, then the offsets that `on_road`
// accepts (none without it, or when the plan has no contact).
SpeedChoice choose_speed(const solver::Trajectory& plan, const scene::Pose& ego, double a0, std::span<const scene::TrackedObject> objects,
                         const PathLead* lead, const drive::IdmParameters& idm, double speed_bound, double dt, double max_jerk,
                         const SpeedChoiceConfig& config = {}, const PreviousChoice& previous = {}, const PathOnRoad& on_road = {});

// `plan`'s path moved `offset` metres to its left (right when negative), along each knot's
// normal, by smoothstep(t / blend_s): knot 0 stays where the ego is, knots from blend_s on
// are the whole offset away. Speeds are the plan's; headings follow the moved positions.
solver::Trajectory shifted_sideways(const solver::Trajectory& plan, double offset, double dt, double blend_s);

}  // namespace hoplan::planners
