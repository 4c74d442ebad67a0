#include "host/planners/speed_choice.h"

#include <algorithm>
#include <cstdio>
#include <stdexcept>

#include "host/planners/hoplan_planner.h"
#include "host/scene/vehicle.h"

namespace hoplan::planners {

namespace {

// A plan's pose and speed at time t, linear between its knots (dt apart; held at the end).
struct Sample {
  scene::Pose pose;  // rear axle, global
  double speed;
};
Sample sample_at(const scene::Pose& ego, const std::vector<solver::State>& k, double dt, double t) {
  const double q = std::clamp(t / dt, 0.0, static_cast<double>(k.size() - 1));
  const std::size_t i = std::min(static_cast<std::size_t>(q), k.size() - 2);
  const double u = q - static_cast<double>(i);
  const solver::State &a = k[i], &b = k[i + 1];
  const scene::Point g = scene::to_global(ego, scene::Point{a.x + u * (b.x - a.x), a.y + u * (b.y - a.y)});
  const double heading = ego.heading + a.heading + u * scene::wrap_angle(b.heading - a.heading);
  return {{g.x, g.y, scene::wrap_angle(heading)}, a.speed + u * (b.speed - a.speed)};
}

std::array<scene::Point, 4> moved_box(const scene::TrackedObject& o, double t) {
  return scene::box_corners({o.center.x + o.vx * t, o.center.y + o.vy * t, o.center.heading}, o.length, o.width);
}

// Too far apart to touch: the rear-axle pose's grown box (half diagonal < 3.6 m, centre
// within 1.5 m of the axle) and the object's; skips the box test for most pairs.
bool far_apart(const scene::Pose& rear_axle, scene::Point object_centre, const scene::TrackedObject& o) {
  return std::hypot(object_centre.x - rear_axle.x, object_centre.y - rear_axle.y) > 5.1 + 0.5 * std::hypot(o.length, o.width);
}

// Metres driven along a plan's knots within the horizon.
double progress_within(const std::vector<solver::State>& k, double dt, double horizon) {
  double m = 0.0;
  for (std::size_t i = 1; i < k.size() && dt * static_cast<double>(i) <= horizon + 1e-9; ++i)
    m += std::hypot(k[i].x - k[i - 1].x, k[i].y - k[i - 1].y);
  return m;
}

// The objects a candidate is scored against: not behind the ego's rear bumper now (braking
// does not avoid a car closing from behind) and not touching the ego already (no speed
// undoes that). The same for every candidate.
std::vector<const scene::TrackedObject*> counted_objects(const scene::Pose& ego, std::span<const scene::TrackedObject> objects,
                                                         const SpeedChoiceConfig& config) {
  const auto now_box = scene::grown_footprint(ego, config.front, config.side);
  std::vector<const scene::TrackedObject*> counted;
  for (const auto& o : objects)
    if (!behind_ego(ego, o) && !scene::boxes_overlap(now_box, o.corners())) counted.push_back(&o);
  return counted;
}

// Scores one candidate (knots dt apart in the ego frame of `ego`, knots[0] = now) against
// the counted objects. `best_progress` is the farthest any candidate goes: a candidate's
// progress term is its share of it.
void score_candidate(SpeedCandidate& c, const scene::Pose& ego, std::span<const scene::TrackedObject* const> counted, double dt,
                     double best_progress, const SpeedChoiceConfig& config) {
  const auto& k = c.plan.states;
  c.contact = false;
  c.ttc_ok = true;
  // nuPlan's TTC steps: 0.1 s up to the bound.
  std::vector<double> taus;
  for (double tau = 0.1; tau < config.ttc_bound + 1e-9; tau += 0.1) taus.push_back(tau);
  std::vector<std::array<scene::Point, 4>> ahead_boxes(taus.size());
  std::vector<scene::Pose> ahead(taus.size());
  const int samples = static_cast<int>(std::lround(config.horizon / config.sample));
  for (int s = 1; s <= samples && !c.contact; ++s) {
    const double t = config.sample * s;
    const Sample e = sample_at(ego, k, dt, t);
    if (e.speed <= 0.05) continue;  // a stopped ego is not at fault, nor does its TTC count
    const auto box = scene::grown_footprint(e.pose, config.front, config.side);
    for (const scene::TrackedObject* o : counted) {
      const scene::Point at{o->center.x + o->vx * t, o->center.y + o->vy * t};
      if (far_apart(e.pose, at, *o)) continue;
      const auto moved = moved_box(*o, t);
      if (behind(e.pose, moved, at)) continue;  // behind the ego there
      if (scene::boxes_overlap(box, moved)) {
        c.contact = true;
        break;
      }
    }
    if (!c.ttc_ok) continue;
    // nuPlan's TTC: the ego going on at its speed and heading meets a track that lies
    // within 30 degrees ahead of it, sooner than the bound.
    for (std::size_t j = 0; j < taus.size(); ++j) {
      const double d = e.speed * taus[j];
      ahead[j] = {e.pose.x + d * std::cos(e.pose.heading), e.pose.y + d * std::sin(e.pose.heading), e.pose.heading};
      ahead_boxes[j] = scene::footprint(ahead[j]);
    }
    for (const scene::TrackedObject* o : counted) {
      const scene::Point at{o->center.x + o->vx * t, o->center.y + o->vy * t};
      if (std::abs(scene::wrap_angle(std::atan2(at.y - e.pose.y, at.x - e.pose.x) - e.pose.heading)) >= 0.5236) continue;
      for (std::size_t j = 0; j < taus.size() && c.ttc_ok; ++j) {
        const double tt = t + taus[j];
        if (far_apart(ahead[j], scene::Point{o->center.x + o->vx * tt, o->center.y + o->vy * tt}, *o)) continue;
        if (scene::boxes_overlap(ahead_boxes[j], moved_box(*o, tt))) c.ttc_ok = false;
      }
      if (!c.ttc_ok) break;
    }
  }
  // Comfort: the acceleration between knots within nuPlan's bounds.
  c.comfortable = true;
  for (std::size_t i = 0; i + 1 < k.size() && dt * static_cast<double>(i) < config.horizon; ++i) {
    const double a = (k[i + 1].speed - k[i].speed) / dt;
    if (a < config.min_accel || a > config.max_accel) c.comfortable = false;
  }
  c.progress = progress_within(k, dt, config.horizon);
  const double share = best_progress > 5.0 ? std::clamp(c.progress / best_progress, 0.0, 1.0) : 1.0;
  c.score = c.contact ? 0.0 : (5.0 * share + 5.0 * (c.ttc_ok ? 1.0 : 0.0) + 2.0 * (c.comfortable ? 1.0 : 0.0)) / 12.0;
}

}  // namespace

solver::Trajectory shifted_sideways(const solver::Trajectory& plan, double offset, double dt, double blend_s) {
  if (!(blend_s > 0.0)) throw std::invalid_argument("shifted_sideways: the blend time must be > 0");
  solver::Trajectory out = plan;
  auto& k = out.states;
  for (std::size_t i = 1; i < k.size(); ++i) {
    const double u = std::min(1.0, dt * static_cast<double>(i) / blend_s), blend = u * u * (3.0 - 2.0 * u);
    const double h = plan.states[i].heading;
    k[i].x -= std::sin(h) * offset * blend;
    k[i].y += std::cos(h) * offset * blend;
  }
  // Headings along the moved path, where it moves (a stopped tail keeps the last one).
  for (std::size_t i = 1; i < k.size(); ++i) {
    const double dx = k[i].x - k[i - 1].x, dy = k[i].y - k[i - 1].y;
    if (std::hypot(dx, dy) > 1e-3) k[i].heading = std::atan2(dy, dx);
    else k[i].heading = k[i - 1].heading;
  }
  return out;
}

SpeedChoice choose_speed(const solver::Trajectory& plan, const scene::Pose& ego, double a0, std::span<const scene::TrackedObject> objects,
                         const PathLead* lead, const drive::IdmParameters& idm, double speed_bound, double dt, double max_jerk,
                         const SpeedChoiceConfig& config, const PreviousChoice& before, const PathOnRoad& on_road) {
  if (plan.states.size() < 2) throw std::invalid_argument("choose_speed: a plan of fewer than 2 knots");
  SpeedChoice out;
  out.candidates.push_back({"plan", plan});
  // No lead: one so far ahead that the IDM drives the free road.
  const PathLead none{1e9, 0.0, 0.0, 0};
  for (double f : config.fractions) {
    drive::IdmParameters p = idm;
    p.target_velocity = std::max(0.1, f * speed_bound);
    char name[32];
    std::snprintf(name, sizeof name, "idm %.1f", f);
    out.candidates.push_back({name, follow_lead(plan, lead ? *lead : none, p, dt, a0, max_jerk)});
  }
  double best_progress = 0.0;
  for (const auto& c : out.candidates) best_progress = std::max(best_progress, progress_within(c.plan.states, dt, config.horizon));
  const auto counted = counted_objects(ego, objects, config);
  for (auto& c : out.candidates) score_candidate(c, ego, counted, dt, best_progress, config);
  // Sideways only when the plan meets something (or a nudge is held), and only where the
  // road goes.
  const bool holding = before.hold_offset && before.offset != 0.0;
  if (on_road && (out.candidates.front().contact || holding))
    for (double d : config.offsets) {
      SpeedCandidate c;
      char name[32];
      std::snprintf(name, sizeof name, "offset %+.1f", d);
      c.name = name;
      c.offset = d;
      c.plan = shifted_sideways(plan, d, dt, config.offset_blend);
      if (!on_road(c.plan)) continue;
      score_candidate(c, ego, counted, dt, best_progress, config);
      if (!c.contact) c.score = std::max(0.0, c.score - config.offset_cost * std::abs(d));
      out.candidates.push_back(std::move(c));
    }
  // The step before's choice holds unless another beats it by the margin (and it has no
  // contact: then the best one, the plan on ties, as if there were no step before). A
  // sideways candidate is found by its offset (which ones are on the road changes from step
  // to step), and it holds only while the plan scores below it: a nudge that has done its
  // work gives way.
  std::size_t previous = before.index;
  if (before.offset != 0.0) {
    previous = out.candidates.size();
    for (std::size_t i = 0; i < out.candidates.size(); ++i)
      if (out.candidates[i].offset == before.offset) previous = i;
  }
  const bool keep = previous < out.candidates.size() && !out.candidates[previous].contact &&
                    (out.candidates[previous].offset == 0.0 || holding || out.candidates.front().score < out.candidates[previous].score);
  out.chosen = keep ? previous : 0;
  const double margin = keep ? config.switch_margin : 1e-9;
  for (std::size_t i = 0; i < out.candidates.size(); ++i)
    if (out.candidates[i].score > out.candidates[out.chosen].score + margin) out.chosen = i;
  return out;
}

}  // namespace hoplan::planners
