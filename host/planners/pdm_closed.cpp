// A PDM-Closed-style planner (tuplan_garage's rule-based anchor): the route centreline,
// 15 proposals (5 fractions of the target speed x lateral offsets -1/0/+1 m) over 4 s at
// 10 Hz driven by IDM, each scored against constant-velocity predictions of the agents
// with the same criteria as nuPlan's metrics (at-fault collision, drivable area, making
// progress as multipliers; progress, TTC and comfort weighted), the best extended to
// 8 s along the centreline; an emergency brake when every proposal collides.
// Proposals are rolled out kinematically along their offset paths (PDM runs its LQR +
// bicycle model there; here the simulator's own controller tracks the chosen one).
#include <algorithm>
#include <cmath>

#include "host/planners/planners.h"
#include "host/drive/route_path.h"
#include "host/scene/vehicle.h"

namespace hoplan::planners {

namespace {

constexpr double kProposalHorizon = 4.0, kStep = 0.1;
constexpr double kSpeedFractions[5] = {0.2, 0.4, 0.6, 0.8, 1.0};
constexpr double kOffsets[3] = {-1.0, 0.0, 1.0};

struct Rollout {
  std::vector<scene::Pose> poses;  // rear axle, every 0.1 s from now (k = 0 is now)
  std::vector<double> speed, accel;
  double progress = 0.0, final_arc = 0.0, final_speed = 0.0;
  double score = 0.0;
};

class PdmClosedPlanner : public sim::Planner {
 public:
  std::string name() const override { return "pdm_closed"; }
  void initialize(const sim::PlannerInitialization& init) override {
    init_ = init;
    follower_.reset();
  }

  sim::Trajectory compute_trajectory(const sim::PlannerInput& in) override {
    const scene::Map& map = *init_.map;
    const scene::EgoState& ego = in.ego();
    const double s0 = follower_.update(map, init_.route_roadblock_ids, ego.rear_axle, {200.0, 150.0, 20.0, 40.0}, "pdm_closed");
    const scene::MapId here = follower_.element();
    const std::vector<double> stops = drive::red_stop_arcs(path(), in.traffic_lights);
    const auto nearby = drive::objects_within(in.objects(), ego.rear_axle.point(), 60.0);
    double limit = 15.0;
    if (const auto lim = drive::speed_limit(map, here); lim && *lim > 0.0) limit = *lim;

    // Constant-velocity predictions of the agents every 0.1 s over the proposal horizon
    // and the 1 s TTC look-ahead, shared by all proposals.
    predictions_.clear();
    projected_.clear();
    for (int k = 0; k <= static_cast<int>(std::lround((kProposalHorizon + 1.0) / kStep)); ++k) {
      predictions_.push_back(predicted(nearby, k * kStep));
      // Each predicted box projected onto the centreline once, for every proposal.
      std::vector<Projected> pk;
      for (const auto& o : predictions_.back()) {
        Projected pr;
        const auto corners = o.corners();
        for (int c = 0; c < 4; ++c) {
          const auto q = path().project_near(corners[static_cast<size_t>(c)], s0, 5.0, 120.0);
          pr.arc[c] = q.arc, pr.lat[c] = q.lateral;
        }
        const auto q = path().project_near(o.center.point(), s0, 5.0, 120.0);
        pr.arc[4] = q.arc, pr.lat[4] = q.lateral;
        pr.half_length = 0.5 * o.length, pr.half_width = 0.5 * o.width;
        const double dh = scene::wrap_angle(o.center.heading - path().heading(std::clamp(q.arc, 0.0, path().length())));
        pr.speed = scene::is_agent(o.type) ? o.speed() * std::cos(dh) : 0.0;
        pk.push_back(pr);
      }
      projected_.push_back(std::move(pk));
    }
    std::vector<Rollout> rollouts;
    for (double frac : kSpeedFractions)
      for (double off : kOffsets) rollouts.push_back(rollout(ego, s0, frac * limit, off, stops));
    double best_progress = 0.0;
    for (const auto& r : rollouts) best_progress = std::max(best_progress, r.progress);
    for (auto& r : rollouts) r.score = score(map, r, best_progress);
    const auto best = std::max_element(rollouts.begin(), rollouts.end(), [](const Rollout& a, const Rollout& b) { return a.score < b.score; });
    Rollout chosen = *best;
    if (best->score <= 0.0) chosen = brake(ego, s0);
    // The proposal, then on along the centreline at its final speed to 8 s.
    std::vector<sim::TrajectoryPoint> pts;
    for (size_t k = 0; k < chosen.poses.size(); ++k)
      pts.push_back({in.time_us + static_cast<std::int64_t>(k) * 100'000, k == 0 ? ego.rear_axle : chosen.poses[k]});
    double arc = chosen.final_arc;
    for (int k = static_cast<int>(chosen.poses.size()); k <= 80; ++k) {
      arc = std::min(arc + chosen.final_speed * kStep, path().length());
      pts.push_back({in.time_us + static_cast<std::int64_t>(k) * 100'000, path().pose(arc)});
    }
    return sim::Trajectory(std::move(pts));
  }

 private:
  Rollout rollout(const scene::EgoState& ego, double s0, double target, double offset, const std::vector<double>& stops) const {
    Rollout r;
    drive::IdmParameters p;
    p.target_velocity = std::max(target, 0.1);
    p.decel_max = 3.0;
    p.accel_max = 1.5;
    double v = std::max(ego.vx, 0.0), arc = s0;
    // The lateral offset blends in over the first 2 s (smoothstep) from the ego's own.
    const double lat0 = path().project_near(ego.rear_axle.point(), s0, 1.0, 1.0).lateral;
    const int n = static_cast<int>(std::lround(kProposalHorizon / kStep));
    for (int k = 0; k <= n; ++k) {
      const double u = std::min(1.0, k * kStep / 2.0), blend = u * u * (3.0 - 2.0 * u);
      const double lat = lat0 + (offset - lat0) * blend;
      r.poses.push_back(path().pose(arc, lat));
      r.speed.push_back(v);
      const drive::Leader lead = leader(projected_[static_cast<size_t>(k)], arc, lat, stops);
      const double a = drive::idm_acceleration(p, v, lead.gap, lead.speed);
      r.accel.push_back(a);
      const double v_next = std::max(0.0, v + a * kStep);
      arc = std::min(arc + 0.5 * (v + v_next) * kStep, path().length());
      v = v_next;
    }
    r.progress = arc - s0;
    r.final_arc = arc;
    r.final_speed = v;
    return r;
  }

  struct Projected {
    double arc[5], lat[5];  // 4 corners, centre
    double half_length, half_width, speed;
  };
  // The nearest projected obstacle ahead of arc s in the corridor of a proposal at lateral offset lat.
  static drive::Leader leader(const std::vector<Projected>& objects, double s, double lat, const std::vector<double>& stops) {
    const double front = scene::kPacifica.front_length, hw = 0.5 * scene::kPacifica.width;
    drive::Leader best;
    for (const auto& o : objects) {
      double nearest = INFINITY;
      for (int c = 0; c < 4; ++c)
        if (o.arc[c] > s && o.arc[c] < s + 80.0 && std::abs(o.lat[c] - lat) < hw + 0.2) nearest = std::min(nearest, o.arc[c]);
      if (o.arc[4] > s && std::abs(o.lat[4] - lat) < hw + o.half_width) nearest = std::min(nearest, o.arc[4] - o.half_length);
      if (nearest - s - front < best.gap) best = {nearest - s - front, o.speed};
    }
    for (double a : stops) {
      const double gap = a - s - front;
      if (gap > -0.5 && gap < best.gap) best = {std::max(gap, 0.0), 0.0};
    }
    return best;
  }

  static std::vector<scene::TrackedObject> predicted(const std::vector<scene::TrackedObject>& objects, double t) {
    std::vector<scene::TrackedObject> out = objects;
    for (auto& o : out) o.center.x += o.vx * t, o.center.y += o.vy * t;
    return out;
  }

  double score(const scene::Map& map, const Rollout& r, double best_progress) const {
    bool collision = false, off_road = false, ttc_ok = true, comfortable = true;
    for (size_t k = 0; k < r.poses.size(); ++k) {
      const scene::Pose& pose = r.poses[k];
      const auto box = scene::footprint(pose);
      if (k % 2 == 0 && !off_road)  // every 0.2 s
        for (const scene::Point& q : box)
          if (map.distance_to_drivable_area(q, 1.0) > 0.3) off_road = true;
      for (const auto& o : predictions_[k]) {
        if (!scene::boxes_overlap(box, o.corners())) continue;
        // At fault unless the object comes from behind (the ego is then hit).
        if (r.speed[k] > 0.05 && std::abs(scene::wrap_angle(std::atan2(o.center.y - r.poses[k].y, o.center.x - r.poses[k].x) - r.poses[k].heading)) < 2.6)
          collision = true;
      }
      // TTC: the ego continuing at constant velocity for 1 s from here meets something.
      if (ttc_ok && r.speed[k] > 0.005 && k % 5 == 0)
        for (double dt = 0.1; dt < 0.95; dt += 0.1) {
          const scene::Point d{std::cos(r.poses[k].heading) * r.speed[k] * dt, std::sin(r.poses[k].heading) * r.speed[k] * dt};
          const auto moved = scene::footprint({pose.x + d.x, pose.y + d.y, pose.heading});
          for (const auto& o : predictions_[k + static_cast<size_t>(std::lround(dt / kStep))])
            if (scene::boxes_overlap(moved, o.corners()) &&
                std::abs(scene::wrap_angle(std::atan2(o.center.y - r.poses[k].y, o.center.x - r.poses[k].x) - r.poses[k].heading)) < 0.52)
              ttc_ok = false;
        }
      if (r.accel[k] < -4.05 || r.accel[k] > 2.4) comfortable = false;
    }
    const double progress = best_progress > 5.0 ? std::clamp(r.progress / best_progress, 0.0, 1.0) : 1.0;
    const double making_progress = best_progress > 5.0 && r.progress < 0.2 * best_progress ? 0.0 : 1.0;
    const double mult = (collision ? 0.0 : 1.0) * (off_road ? 0.0 : 1.0) * making_progress;
    return mult * (5.0 * progress + 5.0 * (ttc_ok ? 1.0 : 0.0) + 2.0 * (comfortable ? 1.0 : 0.0)) / 12.0;
  }

  Rollout brake(const scene::EgoState& ego, double s0) const {
    Rollout r;
    double v = std::max(ego.vx, 0.0), arc = s0;
    for (int k = 0; k <= 40; ++k) {
      r.poses.push_back(path().pose(arc));
      const double v_next = std::max(0.0, v - 4.0 * kStep);
      arc += 0.5 * (v + v_next) * kStep;
      v = v_next;
    }
    r.final_arc = arc;
    r.final_speed = 0.0;
    return r;
  }

  sim::PlannerInitialization init_;
  const scene::Path& path() const { return follower_.path(); }  // the route centreline
  drive::RouteFollower follower_;
  std::vector<std::vector<scene::TrackedObject>> predictions_;
  std::vector<std::vector<Projected>> projected_;
};

}  // namespace

std::unique_ptr<sim::Planner> make_pdm_closed() { return std::make_unique<PdmClosedPlanner>(); }

}  // namespace hoplan::planners

