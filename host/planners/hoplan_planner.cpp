#include "host/planners/hoplan_planner.h"

#include <chrono>
#include <filesystem>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <utility>

#include "host/metrics/metrics.h"
#include "host/planners/planners.h"
#include "kernels/merge_occupancy.h"
#include "kernels/place_occupancy.h"
#include "host/drive/route_path.h"
#include "host/report/planner_picture.h"
#include "host/solver/problem_json.h"
#include "host/scene/vehicle.h"
#include "host/sim/controller.h"

namespace hoplan::planners {

namespace {

using Clock = std::chrono::steady_clock;

constexpr double kKnotDt = 0.5;  // the network's and the solver's step (T = 16 over 8 s)
// Where a plan still in collision stops: this far before its first colliding knot's
// rear axle (that knot's footprint already overlaps; one knot earlier may not).
constexpr double kStopMargin = 1.0;

ops::ComputeDevice open_device(const std::string& backend) {
  if (backend == "cpu") return ops::ComputeDevice();
  if (backend == "gl") return ops::ComputeDevice::open(ops::Backend::Gl, gl::ContextOptions::from_environment());
  throw std::invalid_argument("hoplan planner: --backend '" + backend + "': expected cpu or gl");
}

nn::Network load_network(const HoplanPlannerConfig& c, const ops::ComputeDevice& device) {
  const nn::NetworkConfig net = nn::network_preset(c.settings.model);
  if (c.random_seed) return nn::Network(net, nn::random_weights(net, *c.random_seed), device);
  return nn::Network::from_file(net, c.settings.weights.empty() ? nn::shipped_weights(c.settings.model) : c.settings.weights, device);
}

// The view of a grid in its own frame, with a margin, for clipping long map polygons.
scene::Aabb grid_view(const kernels::GridSpec& g, double margin) {
  return {g.top_x() - g.rows * g.resolution - margin, g.left_y() - g.cols * g.resolution - margin, g.top_x() + margin,
          g.left_y() + margin};
}

// Hermite basis on [0, 1].
scene::Point hermite(scene::Point p0, scene::Point m0, scene::Point p1, scene::Point m1, double u) {
  const double u2 = u * u, u3 = u2 * u;
  const double h00 = 2 * u3 - 3 * u2 + 1, h10 = u3 - 2 * u2 + u, h01 = -2 * u3 + 3 * u2, h11 = u3 - u2;
  return {h00 * p0.x + h10 * m0.x + h01 * p1.x + h11 * m1.x, h00 * p0.y + h10 * m0.y + h01 * p1.y + h11 * m1.y};
}

// "4.0 s"
std::string seconds_text(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f s", s);
  return buf;
}

// 0 <= v <= the speed limit of the lane the ego is in (or its current speed, if higher:
// v_0 is fixed, so a lower bound could not be met); Bounds' default where none is known.
double lane_speed_bound(const scene::Map& map, const scene::EgoState& ego, const std::vector<scene::MapId>& route) {
  const double v0 = std::max(0.0, ego.vx);
  if (const scene::MapId here = drive::locate(map, ego.rear_axle, route); here != 0)
    if (const auto limit = drive::speed_limit(map, here); limit && *limit > 0.0) return std::max(*limit, v0);
  return std::max(solver::Bounds{}.speed, v0);
}

}  // namespace

std::vector<solver::State> snap_to_path(const scene::Path& path, double s0, const scene::Pose& ego, const std::vector<solver::State>& tau) {
  std::vector<solver::State> out;
  out.reserve(tau.size());
  double arc = 0.0;
  scene::Point prev{0.0, 0.0};
  for (const auto& k : tau) {
    arc += std::hypot(k.x - prev.x, k.y - prev.y);
    prev = {k.x, k.y};
    const scene::Pose at = path.pose(std::min(s0 + arc, path.length()));
    const scene::Point local = scene::to_local(ego, at.point());
    out.push_back({local.x, local.y, scene::wrap_angle(at.heading - ego.heading), k.speed});
  }
  return out;
}

collision::CollisionMapConfig HoplanPlannerConfig::collision_config() {
  collision::CollisionMapConfig c;
  c.grid = kCollisionGrid;
  return c;
}

features::FeatureInput history_feature_input(const sim::PlannerInput& in, std::span<const scene::MapId> route,
                                             std::vector<scene::Frame>& storage) {
  features::FeatureInput fi;
  history_feature_input(in, route, storage, fi);
  return fi;
}

void history_feature_input(const sim::PlannerInput& in, std::span<const scene::MapId> route, std::vector<scene::Frame>& storage,
                           features::FeatureInput& fi) {
  if (in.ego_history.empty() || in.observation_history.size() != in.ego_history.size())
    throw std::invalid_argument("hoplan planner: the history buffer is empty or its ego and observation parts differ in length");
  const int per_step = static_cast<int>(std::lround(features::kHistoryStepS / 0.1));
  const int newest = static_cast<int>(in.ego_history.size()) - 1;
  int past = 0;
  while (past < features::kHistorySteps && newest - (past + 1) * per_step >= 0) ++past;
  // The frames are assigned over the ones already there (their lists keep their storage),
  // and the vector never grows past its reserve: pointers into it stay valid.
  storage.reserve(1 + features::kHistorySteps);
  storage.resize(1 + static_cast<std::size_t>(past));
  scene::Frame& now = storage[0];
  now.timestamp_us = in.time_us;
  now.ego = in.ego();
  now.objects.assign(in.objects().begin(), in.objects().end());
  now.lights.assign(in.traffic_lights.begin(), in.traffic_lights.end());
  fi.current = &now;
  fi.past.clear();
  for (int k = 1; k <= past; ++k) {
    const auto i = static_cast<std::size_t>(newest - k * per_step);
    scene::Frame& f = storage[static_cast<std::size_t>(k)];
    f.timestamp_us = in.ego_history[i].timestamp_us;
    f.ego = in.ego_history[i];
    f.objects.assign(in.observation_history[i].begin(), in.observation_history[i].end());
    f.lights.clear();
    fi.past.push_back(&f);
  }
  fi.route_roadblock_ids = route;
}

void drivable_scene(const scene::Map& map, const features::FeatureInput& in, const kernels::GridSpec& grid, kernels::RasterScene& out) {
  features::build_route_scene(map, in, grid, out);
  // The lane or connector the ego is in, whatever its light says (a red connector the ego
  // is already in must not trap it) and wherever the route is.
  const scene::Pose& ego = in.current->ego.rear_axle;
  if (const scene::MapId here = drive::locate(map, ego, in.route_roadblock_ids); here != 0) {
    const scene::Polygon* poly = nullptr;
    if (const auto* lane = map.lane(here)) poly = &lane->polygon;
    else if (const auto* c = map.lane_connector(here); c && c->polygon.size() >= 3) poly = &c->polygon;
    if (poly) features::EgoFrame{ego, grid_view(grid, 2.0)}.polygon(out, *poly, 0, 1.0f);
  }
}

void static_object_scene(std::span<const scene::TrackedObject> objects, const scene::Pose& ego, const kernels::GridSpec& grid,
                         kernels::RasterScene& out) {
  out.recycle();
  const scene::Aabb view = grid_view(grid, 5.0);
  for (const auto& o : objects) {
    if (scene::is_agent(o.type)) continue;
    const scene::Point c = scene::to_local(ego, o.center.point());
    if (c.x < view.x0 || c.x > view.x1 || c.y < view.y0 || c.y > view.y1) continue;
    out.boxes.push_back({c, scene::wrap_angle(o.center.heading - ego.heading), o.length, o.width, 0, 1.0f});
  }
}

// The non-drivable map's rasters (eq. 1's terms), one place for what each is: the tracked
// agents' boxes at each step (when `tracked`), the drivable area (hard coverage: adjacent
// drivable polygons then leave no partly covered seam) and the static objects. Each scene is
// built into `scene` and handed to draw(which, channels, coverage); channels 1 is a plane
// (every primitive on channel 0). The GL step stages them, the CPU step draws them.
enum class NonDrivableRaster { Tracked, Drivable, Statics };
template <typename Draw>
void non_drivable_rasters(bool tracked, std::span<const scene::TrackedObject> others, std::span<const scene::TrackedObject> objects,
                          const scene::Pose& ego, const scene::Map& map, const features::FeatureInput& fin, const kernels::GridSpec& grid,
                          int steps, double dt, kernels::RasterScene& scene, Draw&& draw) {
  if (tracked) {
    tracked_agent_scene(others, ego, grid, steps, dt, scene);
    draw(NonDrivableRaster::Tracked, steps, kernels::Coverage::AntiAlias2);
  }
  drivable_scene(map, fin, grid, scene);
  draw(NonDrivableRaster::Drivable, 1, kernels::Coverage::Hard);
  static_object_scene(objects, ego, grid, scene);
  draw(NonDrivableRaster::Statics, 1, kernels::Coverage::AntiAlias2);
}

bool behind(const scene::Pose& ego, const std::array<scene::Point, 4>& corners, scene::Point center) {
  const double rear = -scene::kPacifica.rear_length;
  const scene::Point c = scene::to_local(ego, center);
  if (c.x < rear && std::abs(c.y) < 0.5 * scene::kPacifica.width) return true;  // in line, closing from behind
  for (const scene::Point& p : corners)
    if (scene::to_local(ego, p).x >= rear) return false;
  return true;
}

bool behind_ego(const scene::Pose& ego, const scene::TrackedObject& o) { return behind(ego, o.corners(), o.center.point()); }

void tracked_agent_scene(std::span<const scene::TrackedObject> objects, const scene::Pose& ego, const kernels::GridSpec& grid, int steps,
                         double dt, kernels::RasterScene& out) {
  out.recycle();
  const scene::Aabb view = grid_view(grid, 5.0);
  for (const auto& o : objects) {
    if (!scene::is_agent(o.type)) continue;
    if (behind_ego(ego, o)) continue;
    const double heading = scene::wrap_angle(o.center.heading - ego.heading);
    for (int t = 0; t < steps; ++t) {
      const double time = dt * (t + 1);
      const scene::Point c = scene::to_local(ego, scene::Point{o.center.x + o.vx * time, o.center.y + o.vy * time});
      if (c.x < view.x0 || c.x > view.x1 || c.y < view.y0 || c.y > view.y1) continue;
      out.boxes.push_back({c, heading, o.length, o.width, t, 1.0f});
    }
  }
}

void place_on_grid(const Tensor& src, const kernels::GridSpec& sg, const kernels::GridSpec& dg, Tensor& dst) {
  if (src.shape().size() != 4 || src.shape()[2] != sg.rows || src.shape()[3] != sg.cols)
    throw std::invalid_argument("place_on_grid: source " + shape_string(src.shape()) + " is not [1, T, " + std::to_string(sg.rows) + ", " +
                                std::to_string(sg.cols) + "]");
  if (std::abs(sg.resolution - dg.resolution) > 1e-12) throw std::invalid_argument("place_on_grid: the grids' resolutions differ");
  const kernels::GridOffset offset = kernels::grid_offset(sg, dg);
  const int steps = src.shape()[1];
  dst.resize({1, steps, dg.rows, dg.cols});  // in place when the shape holds (every step of a planner): no allocation
  kernels::place_occupancy_cpu(src.view(), offset, 0.0f, nullptr, dst.view());
}

void decode_trajectory(const Tensor& trajectory, std::vector<solver::State>& tau) {
  const std::size_t n = trajectory.storage().size();
  if (n == 0 || n % 3 != 0) throw std::invalid_argument("hoplan planner: the trajectory head gave " + std::to_string(n) + " values, not T x 3");
  tau.resize(n / 3);
  for (std::size_t t = 0; t < tau.size(); ++t) {
    const float* p = trajectory.data() + 3 * t;
    tau[t] = {p[0], p[1], p[2], 0.0};
  }
}

solver::Trajectory tau_as_plan(const scene::EgoState& ego, const std::vector<solver::State>& tau, double dt) {
  solver::Trajectory t;
  t.states.reserve(tau.size() + 1);
  t.states.push_back({0.0, 0.0, 0.0, std::max(0.0, ego.vx)});
  for (const solver::State& k : tau) {
    const solver::State& prev = t.states.back();
    t.states.push_back({k.x, k.y, k.heading, std::hypot(k.x - prev.x, k.y - prev.y) / dt});
  }
  return t;
}

sim::Trajectory to_global_trajectory(const scene::Pose& ego, std::int64_t now_us, const solver::Trajectory& t, double dt, double sample_s) {
  const auto& s = t.states;
  if (s.size() < 2) throw std::invalid_argument("to_global_trajectory: fewer than two knots");
  const double horizon = dt * static_cast<double>(s.size() - 1);
  const int samples = static_cast<int>(std::floor(horizon / sample_s + 1e-9));
  std::vector<sim::TrajectoryPoint> pts;
  pts.reserve(static_cast<std::size_t>(samples) + 2);
  auto add = [&](double time) {
    const double q = std::min(time / dt, static_cast<double>(s.size() - 1));
    const std::size_t k = std::min(static_cast<std::size_t>(q), s.size() - 2);
    const double u = q - static_cast<double>(k);
    const solver::State &a = s[k], &b = s[k + 1];
    const scene::Point ma{a.speed * dt * std::cos(a.heading), a.speed * dt * std::sin(a.heading)};
    const scene::Point mb{b.speed * dt * std::cos(b.heading), b.speed * dt * std::sin(b.heading)};
    const scene::Point local = hermite({a.x, a.y}, ma, {b.x, b.y}, mb, u);
    const scene::Point g = scene::to_global(ego, local);
    // The heading turns the short way from knot k to k + 1 (the result is wrapped, so the
    // knots' headings need no unwrapping first, and nothing is allocated for them).
    const double turn = scene::wrap_angle(b.heading - a.heading);
    pts.push_back({now_us + static_cast<std::int64_t>(std::llround(time * 1e6)),
                   {g.x, g.y, scene::wrap_angle(ego.heading + a.heading + u * turn)}});
  };
  for (int i = 0; i <= samples; ++i) add(i * sample_s);
  if (horizon - samples * sample_s > 1e-6) add(horizon);
  return sim::Trajectory(std::move(pts));
}

namespace {

// Distance and speed along a jerk-limited stop: the acceleration goes from a0 to -decel at
// max_jerk, then holds until the speed is 0. Sampled every dt for n samples.
struct StopProfile {
  std::vector<double> s, v;
};
StopProfile stop_profile(double v0, double a0, double decel, double max_jerk, double dt, std::size_t n) {
  StopProfile p;
  double s = 0.0, v = v0, a = std::max(a0, -decel);
  const double h = 0.01;  // integration step, s
  const int per = static_cast<int>(std::lround(dt / h));
  for (std::size_t i = 0; i < n; ++i) {
    p.s.push_back(s);
    p.v.push_back(v);
    for (int q = 0; q < per && v > 0.0; ++q) {
      a = std::isfinite(max_jerk) ? std::max(-decel, a - max_jerk * h) : -decel;
      const double v1 = std::max(0.0, v + a * h);
      s += 0.5 * (v + v1) * h;
      v = v1;
    }
  }
  return p;
}

}  // namespace

namespace {

// The knots' polyline, by arc length: where a plan's path goes, whatever its speed.
class KnotPath {
 public:
  explicit KnotPath(const std::vector<solver::State>& k) : k_(k), arc_{0.0} {
    for (std::size_t i = 1; i < k.size(); ++i) arc_.push_back(arc_.back() + std::hypot(k[i].x - k[i - 1].x, k[i].y - k[i - 1].y));
  }
  double arc(std::size_t i) const { return arc_[i]; }
  double length() const { return arc_.back(); }
  // The point at arc s (straight on beyond the end; along the first heading if the knots
  // do not move), its heading the segment's.
  solver::State at(double s) const {
    std::size_t i = 1;
    while (i + 1 < k_.size() && arc_[i] < s) ++i;
    if (k_.size() < 2 || arc_[i] - arc_[i - 1] < 1e-9)
      return solver::State{k_[0].x + s * std::cos(k_[0].heading), k_[0].y + s * std::sin(k_[0].heading), k_[0].heading, 0.0};
    const double u = (s - arc_[i - 1]) / (arc_[i] - arc_[i - 1]);
    const solver::State &a = k_[i - 1], &b = k_[i];
    return solver::State{a.x + u * (b.x - a.x), a.y + u * (b.y - a.y), std::atan2(b.y - a.y, b.x - a.x), 0.0};
  }
  // The nearest point of the polyline to p: its arc, signed lateral offset (left +) and
  // the segment's heading. Before the start and beyond the end the first and last
  // segments run on straight, so a point ahead of a short plan still projects.
  struct Projection {
    double arc, lateral, heading;
  };
  std::optional<Projection> project(scene::Point p) const {
    std::optional<Projection> best;
    double best_d = INFINITY;
    for (std::size_t i = 1; i < k_.size(); ++i) {
      const double len = arc_[i] - arc_[i - 1];
      if (len < 1e-9) continue;
      const double tx = (k_[i].x - k_[i - 1].x) / len, ty = (k_[i].y - k_[i - 1].y) / len;
      double u = (p.x - k_[i - 1].x) * tx + (p.y - k_[i - 1].y) * ty;
      const bool first = !best, last = i + 1 == k_.size();
      u = std::min(last ? INFINITY : len, std::max(first ? -INFINITY : 0.0, u));
      const double lat = -(p.x - k_[i - 1].x) * ty + (p.y - k_[i - 1].y) * tx;
      const double dx = p.x - (k_[i - 1].x + u * tx), dy = p.y - (k_[i - 1].y + u * ty);
      const double d = std::hypot(dx, dy);
      if (d < best_d) {
        best_d = d;
        best = Projection{arc_[i - 1] + u, lat, std::atan2(ty, tx)};
      }
    }
    return best;
  }

 private:
  const std::vector<solver::State>& k_;
  std::vector<double> arc_;
};

}  // namespace

solver::Trajectory stop_along(const solver::Trajectory& plan, double stop_arc, double max_decel, double dt, double a0, double max_jerk) {
  const auto& k = plan.states;
  if (k.empty()) throw std::invalid_argument("stop_along: an empty plan");
  const KnotPath path(k);
  auto at = [&](double s) { return path.at(s); };
  const double v0 = std::max(0.0, k[0].speed);
  // The gentlest deceleration whose stop lies within stop_arc (bisection: the distance
  // falls as the deceleration grows); max_decel when even that overshoots.
  double decel = max_decel;
  if (v0 > 0.0 && stop_arc > 1e-6) {
    if (!std::isfinite(max_jerk)) {
      decel = std::min(max_decel, v0 * v0 / (2.0 * stop_arc));
    } else {
      auto distance = [&](double d) { return stop_profile(v0, a0, d, max_jerk, 1.0, 60).s.back(); };
      if (distance(max_decel) < stop_arc) {
        double lo = 1e-3, hi = max_decel;
        for (int it = 0; it < 40; ++it) {
          const double mid = 0.5 * (lo + hi);
          (distance(mid) > stop_arc ? lo : hi) = mid;
        }
        decel = hi;
      }
    }
  }
  const StopProfile prof = stop_profile(v0, a0, decel, max_jerk, dt, k.size());
  solver::Trajectory out;
  for (std::size_t i = 0; i < k.size(); ++i) {
    solver::State st = i == 0 ? k[0] : at(prof.s[i]);
    if (i > 0 && prof.s[i] < 1e-9) st.heading = k[0].heading;
    st.speed = prof.v[i];
    out.states.push_back(st);
    if (i + 1 < k.size()) out.controls.emplace_back(0.0, (prof.v[i + 1] - prof.v[i]) / dt);
  }
  return out;
}

solver::Trajectory retime_along(const solver::Trajectory& plan, const scene::Path& lane, const scene::Pose& ego, const drive::IdmProfile& prof,
                                double dt) {
  const auto& k = plan.states;
  if (k.size() < 2 || prof.arc.size() != k.size()) throw std::invalid_argument("retime_along: the profile's knots are not the plan's");
  const KnotPath path(k);
  // Where the plan's end lies on the lane: beyond it, the lane goes on from there.
  const scene::Point end = scene::to_global(ego, scene::Point{k.back().x, k.back().y});
  const double lane_end = lane.project_near(end, 0.5 * lane.length(), lane.length(), lane.length()).arc;
  solver::Trajectory out;
  out.states.push_back(k[0]);
  for (std::size_t i = 1; i < k.size(); ++i) {
    const double s = prof.arc[i];
    solver::State st;
    if (s <= path.length()) {
      st = path.at(s);
      if (s < 1e-9) st.heading = k[0].heading;
    } else {
      const scene::Pose at = lane.pose(std::min(lane_end + (s - path.length()), lane.length()));
      const scene::Point local = scene::to_local(ego, at.point());
      st = {local.x, local.y, scene::wrap_angle(at.heading - ego.heading), 0.0};
    }
    st.speed = prof.speed[i];
    out.controls.emplace_back(0.0, (st.speed - out.states.back().speed) / dt);
    out.states.push_back(st);
  }
  return out;
}

std::optional<PathLead> lead_on_plan(const scene::Pose& ego, const std::vector<solver::State>& knots,
                                    std::span<const scene::TrackedObject> objects, const LeadRule& rule) {
  if (knots.size() < 2) return std::nullopt;
  const KnotPath path(knots);
  const double half_width = 0.5 * scene::kPacifica.width;
  std::optional<PathLead> best;
  for (std::size_t i = 0; i < objects.size(); ++i) {
    const scene::TrackedObject& o = objects[i];
    if (o.type != scene::ObjectType::Vehicle && o.type != scene::ObjectType::Bicycle) continue;
    const scene::Point c = scene::to_local(ego, o.center.point());
    const auto proj = path.project(c);
    if (!proj || proj->arc <= 0.0 || proj->arc > path.length() + rule.beyond) continue;
    if (std::abs(proj->lateral) > half_width + 0.5 * o.width + rule.lateral_margin) continue;
    const double rel = scene::wrap_angle(o.center.heading - ego.heading - proj->heading);
    if (std::abs(rel) > rule.max_heading) continue;
    // Its velocity along the path there (a car backing towards the ego counts as 0).
    const double heading = ego.heading + proj->heading;
    const double along = std::max(0.0, o.vx * std::cos(heading) + o.vy * std::sin(heading));
    if (!best || proj->arc < best->arc) best = PathLead{proj->arc, along, 0.5 * o.length, i};
  }
  return best;
}

solver::Trajectory follow_lead(const solver::Trajectory& plan, const PathLead& lead, const drive::IdmParameters& idm, double dt, double a0,
                               double max_jerk) {
  const auto& k = plan.states;
  if (k.size() < 2) throw std::invalid_argument("follow_lead: a plan of fewer than 2 knots");
  const KnotPath path(k);
  const drive::IdmParameters& p = idm;
  const double front = scene::kPacifica.front_length;
  const double h = 0.1;  // integration step, s
  const int per = std::max(1, static_cast<int>(std::lround(dt / h)));
  solver::Trajectory out;
  out.states.push_back(k[0]);
  double s = 0.0, v = std::max(0.0, k[0].speed), a = a0;
  for (std::size_t i = 1; i < k.size(); ++i) {
    for (int q = 1; q <= per; ++q) {
      const double t = dt * static_cast<double>(i - 1) + h * q;
      const double gap = lead.arc + lead.speed * t - lead.half_length - (s + front);
      const double target = drive::idm_acceleration(p, v, gap, lead.speed);
      a = std::isfinite(max_jerk) ? std::clamp(target, a - max_jerk * h, a + max_jerk * h) : target;
      a = std::max(a, -p.decel_max);
      const double v1 = std::max(0.0, v + a * h);
      s += 0.5 * (v + v1) * h;
      v = v1;
      // Never ahead of the plan: the plan's arc and speed at t, linear between its knots.
      const double u = static_cast<double>(q) / per;
      const double plan_s = path.arc(i - 1) + u * (path.arc(i) - path.arc(i - 1));
      if (s > plan_s) {
        s = plan_s;
        v = std::min(v, k[i - 1].speed + u * (k[i].speed - k[i - 1].speed));
        a = std::min(a, (k[i].speed - k[i - 1].speed) / dt);
      }
    }
    solver::State st = path.at(s);
    if (s < 1e-9) st.heading = k[0].heading;
    if (s >= path.arc(i) - 1e-9) st = k[i];  // on the plan: its own knot
    st.speed = v;
    out.controls.emplace_back(0.0, (v - out.states.back().speed) / dt);
    out.states.push_back(st);
  }
  return out;
}

namespace {

// The objects an object check considers: those not behind the ego now (once, not at every
// knot); only the pedestrians among them with `pedestrians_only`.
std::vector<const scene::TrackedObject*> not_behind(const scene::Pose& ego, std::span<const scene::TrackedObject> objects,
                                                    bool pedestrians_only = false) {
  std::vector<const scene::TrackedObject*> out;
  for (const auto& o : objects)
    if ((!pedestrians_only || o.type == scene::ObjectType::Pedestrian) && !behind_ego(ego, o)) out.push_back(&o);
  return out;
}

// The object checks' contact test: the ego at `pose`, its footprint grown by the check's
// margins, against each object moved at constant velocity for t seconds and not behind it
// there (`behind`); pedestrians also where they are on the way (ObjectCheck::pedestrian_swept).
bool meets_object_ahead(const scene::Pose& pose, double t, std::span<const scene::TrackedObject* const> ahead, const ObjectCheck& check) {
  constexpr double kSweptStep = 0.5;  // s: a pedestrian walks ~0.7 m, less than its box and the ego's width
  const auto ego_box = scene::grown_footprint(pose, check.front, check.side);
  auto meets_at = [&](const scene::TrackedObject& o, double time) {
    const scene::Pose moved{o.center.x + o.vx * time, o.center.y + o.vy * time, o.center.heading};
    const auto box = scene::box_corners(moved, o.length, o.width);
    return !behind(pose, box, moved.point()) && scene::boxes_overlap(ego_box, box);
  };
  for (const scene::TrackedObject* o : ahead) {
    if (meets_at(*o, t)) return true;
    if (!check.pedestrian_swept || o->type != scene::ObjectType::Pedestrian) continue;
    for (double time = 0.0; time < t - 1e-9; time += kSweptStep)
      if (meets_at(*o, time)) return true;
  }
  return false;
}

}  // namespace

std::optional<std::size_t> first_object_contact(const scene::Pose& ego, const std::vector<solver::State>& knots,
                                                std::span<const scene::TrackedObject> objects, double dt, const ObjectCheck& check) {
  const std::size_t last = std::min(knots.size(), static_cast<std::size_t>(check.horizon) + 1);
  const auto ahead = not_behind(ego, objects);
  for (std::size_t k = 1; k < last; ++k) {
    const scene::Point at = scene::to_global(ego, scene::Point{knots[k].x, knots[k].y});
    if (meets_object_ahead({at.x, at.y, ego.heading + knots[k].heading}, dt * static_cast<double>(k), ahead, check)) return k;
  }
  return std::nullopt;
}

double first_contact_arc(const scene::Pose& ego, const std::vector<solver::State>& knots, std::size_t hit,
                         std::span<const scene::TrackedObject> objects, double dt, const ObjectCheck& check) {
  constexpr double kStep = 0.1;  // m
  const KnotPath path(knots);
  if (hit >= knots.size()) return path.length();
  if (hit == 0) return 0.0;
  const auto ahead = not_behind(ego, objects, true);
  const double t = dt * static_cast<double>(hit), end = path.arc(hit);
  for (double s = path.arc(hit - 1); s < end; s += kStep) {
    const solver::State st = path.at(s);
    const scene::Point at = scene::to_global(ego, scene::Point{st.x, st.y});
    if (meets_object_ahead({at.x, at.y, ego.heading + st.heading}, t, ahead, check)) return s;
  }
  return end;
}

std::optional<TrackedContact> tracked_contact(const scene::EgoState& ego, const sim::Trajectory& plan,
                                              std::span<const scene::TrackedObject> objects, double knot_dt, const ObjectCheck& check) {
  constexpr double kStoppedEgo = 0.05;  // m/s: nuPlan's stopped-ego speed
  const sim::LqrParameters lqr;
  const int steps = static_cast<int>(std::lround(knot_dt * check.horizon / lqr.discretization_time));
  const std::vector<scene::EgoState> states = sim::roll_out(ego, plan, steps, lqr);
  const auto ahead = not_behind(ego.rear_axle, objects);
  std::optional<TrackedContact> contact;
  double arc = 0.0;
  scene::Point last = ego.rear_axle.point();
  for (std::size_t i = 0; i < states.size(); ++i) {
    const scene::EgoState& s = states[i];
    arc += std::hypot(s.rear_axle.x - last.x, s.rear_axle.y - last.y);
    last = s.rear_axle.point();
    if (contact || std::abs(s.vx) <= kStoppedEgo) continue;
    if (meets_object_ahead(s.rear_axle, 1e-6 * static_cast<double>(s.timestamp_us - ego.timestamp_us), ahead, check))
      contact = TrackedContact{static_cast<int>(i) + 1, arc, 0.0};
  }
  if (contact) contact->stop = arc;
  return contact;
}

void agents_clear_of_ego(const scene::Pose& ego, std::span<const scene::TrackedObject> objects, std::vector<scene::TrackedObject>& out) {
  out.clear();
  const auto box = scene::footprint(ego);
  for (const auto& o : objects)
    if (!scene::is_agent(o.type) || !scene::boxes_overlap(box, o.corners())) out.push_back(o);
}

HoplanPlanner::HoplanPlanner(HoplanPlannerConfig config)
    : config_(std::move(config)),
      device_(open_device(config_.settings.backend)),
      features_(device_),
      network_(load_network(config_, device_)),
      raster_(device_),
      collision_ops_(device_) {
  network_.set_download_features(false);  // the planner reads the three heads only
}

HoplanPlanner::~HoplanPlanner() {
  if (device_.uses_gl()) device_.runtime().make_current();
}

void HoplanPlanner::build_map(const std::vector<solver::State>& reference) {
  if (device_.uses_gl())
    collision::build_collision_map_resident(collision_ops_, config_.collision, agent_shape_, network_.gpu_heatmap().buffer,
                                            network_.gpu_heatmap().shape, reference, step_.map, read_maps());
  else
    collision::build_collision_map(collision_ops_, config_.collision, step_.agent, step_.statics, step_.drivable, outputs_->heatmap,
                                   reference, step_.map);
}

void HoplanPlanner::initialize(const sim::PlannerInitialization& init) {
  if (!init.map) throw std::invalid_argument("hoplan planner: initialize without a map");
  init_ = init;
  route_.reset();
  previous_choice_ = {};
  plan_contact_us_ = 0;
  lane_refusal_ = {};
}

std::string HoplanPlanner::solve_along(const std::vector<solver::State>& reference, const scene::EgoState& ego, double speed_bound,
                                       bool map_points) {
  solver::Problem& p = step_.problem;
  p.dt = kKnotDt;
  p.initial = {0.0, 0.0, 0.0, std::max(0.0, ego.vx)};
  p.reference = reference;
  p.collision = collision::to_solver_points(step_.map.collision, config_.collision.grid);
  p.heatmap = collision::to_solver_points(step_.map.heatmap, config_.collision.heatmap_grid);
  if (!map_points) {  // the map then need not be the reference's
    for (auto& points : p.collision) points.clear();
    for (auto& points : p.heatmap) points.clear();
  }
  p.weights = config_.weights;
  p.bounds.speed = speed_bound;
  if (config_.step_problems && picture_step_) step_problems_.push_back(p);  // written after the timed stages
  step_.result = solver::solve(p, config_.solver);
  switch (step_.result.status) {
    case solver::Status::InvalidInput: {
      // The reference itself is unusable (not finite): brake straight ahead.
      solver::Problem straight = p;
      for (std::size_t k = 0; k < straight.reference.size(); ++k)
        straight.reference[k] = {p.initial.speed * kKnotDt * static_cast<double>(k + 1) + 1.0, 0.0, 0.0, 0.0};
      straight.collision.assign(straight.reference.size(), {});
      straight.heatmap.assign(straight.reference.size(), {});
      step_.result.trajectory = solver::braking_fallback(straight);
      return "invalid problem (" + step_.result.message + "): braking straight ahead";
    }
    case solver::Status::Fallback:
      return "post-solver failed (" + step_.result.message + "): braking along tau^";
    case solver::Status::BestIterate:
      return "post-solver stopped early (" + step_.result.message + "): its last feasible iterate";
    case solver::Status::Solved:
    case solver::Status::Acceptable:
      break;
  }
  return {};
}

std::optional<double> HoplanPlanner::route_arc(const scene::Map& map, const scene::Pose& ego) {
  try {
    return route_.update(map, init_.route_roadblock_ids, ego, {150.0, 120.0, 30.0, 60.0}, "hoplan");
  } catch (const std::runtime_error&) {
    route_.reset();
    return std::nullopt;  // on no lane: no lane to snap to or to drive the IDM along
  }
}

std::size_t HoplanPlanner::map_hit() const { return map_hit(step_.result.trajectory.states); }

std::size_t HoplanPlanner::map_hit(const std::vector<solver::State>& knots, std::size_t last) const {
  // Without map_check_agents only the map's static part: the tracked agents are the object
  // check's, and the network's blurred occupancy stays a cost in the solver instead of a
  // wall (a queue's gaps read as occupied).
  const Tensor& checked = config_.map_check_agents ? step_.map.non_drivable : static_nd_;
  const int steps = step_.map.non_drivable.shape()[1];
  const kernels::GridSpec& grid = config_.collision.grid;
  // More than the ego covers now: an ego already over a route edge (a corner cut) would
  // otherwise read every knot as a collision and stay stopped for good.
  const solver::State here[2] = {knots.front(), knots.front()};
  const float now = collision::footprint_overlap(checked, grid, here, steps).front();
  const float limit = config_.collision.collision_threshold + (std::isfinite(now) ? now : 0.0f);
  const auto density = collision::footprint_overlap(checked, grid, std::span(knots).first(std::min(last, knots.size())), steps);
  for (std::size_t k = 0; k < density.size(); ++k)
    if (density[k] >= limit) return k + 1;
  return 0;
}

HoplanPlanner::FirstSolve HoplanPlanner::solve_on_lane_aside(const scene::EgoState& ego, double speed_bound, double lane_arc, bool map_points,
                                                          std::string& failed) {
  const std::vector<solver::State> lane_ref = snap_to_path(route_.path(), lane_arc, ego.rear_axle, step_.tau);
  // The first solve is kept aside in case it stays. Its map too (swapped out, not copied)
  // when the lane's solve takes points: they are picked along the reference. Without them
  // the first map serves, as its non-drivable map (what the stop checks read) does not
  // depend on the reference.
  FirstSolve first{std::move(step_.problem), std::move(step_.result), map_points};
  if (map_points) {
    std::swap(step_.map, spare_map_);
    build_map(lane_ref);
  }
  failed = solve_along(lane_ref, ego, speed_bound, map_points);
  return first;
}

void HoplanPlanner::restore(FirstSolve&& first) {
  if (first.own_map) std::swap(step_.map, spare_map_);
  step_.problem = std::move(first.problem);
  step_.result = std::move(first.result);
}

std::string HoplanPlanner::solve_on_lane(const scene::EgoState& ego, double speed_bound, double lane_arc) {
  const std::size_t first_hit = map_hit();
  if (first_hit == 0) return {};
  std::string failed;
  FirstSolve first = solve_on_lane_aside(ego, speed_bound, lane_arc, true, failed);
  // Kept if it solved and collides later than the first, or not at all.
  const std::size_t lane_hit = failed.empty() ? map_hit() : 0;
  if (failed.empty() && (lane_hit == 0 || lane_hit > first_hit))
    return "tau^ off the drivable area at " + seconds_text(kKnotDt * static_cast<double>(first_hit)) + ": solved along the route's lane";
  restore(std::move(first));
  return {};
}

void HoplanPlanner::apply_speed_rules(const sim::PlannerInput& in, double speed_bound, const std::optional<double>& lane_arc,
                                      std::vector<std::string>& notes) {
  if (config_.idm_speed && lane_arc) notes.push_back(drive_at_idm_speed(in, speed_bound, *lane_arc));
  if (config_.follow_leads) follow_the_lead(in, speed_bound);
  if (config_.speed_choice) notes.push_back(choose_the_speed(in, speed_bound));
}

std::string HoplanPlanner::pass_along_the_lane(const sim::PlannerInput& in, double speed_bound, double lane_arc) {
  const scene::EgoState& ego = in.ego();
  const auto contact = [&] {
    return first_object_contact(ego.rear_axle, step_.result.trajectory.states, others_, kKnotDt, config_.object_check_config);
  };
  const auto hit = contact();
  if (!hit) return {};
  // Where the stop check would stop this plan: the lane's plan must get at least as far.
  const double first_stop = first_contact_arc(ego.rear_axle, step_.result.trajectory.states, *hit, others_, kKnotDt,
                                              config_.object_check_config) - kStopMargin;
  const std::size_t first_map_hit = map_hit();
  const PreviousChoice choice_before = previous_choice_;
  const std::int64_t contact_before = plan_contact_us_;
  std::string failed;
  FirstSolve first = solve_on_lane_aside(ego, speed_bound, lane_arc, true, failed);
  if (failed.empty()) {
    std::vector<std::string> lane_notes;
    apply_speed_rules(in, speed_bound, lane_arc, lane_notes);
    const auto lane_hit = contact();
    const std::size_t lane_map_hit = map_hit();
    const bool keeps_road = lane_map_hit == 0 || (first_map_hit != 0 && lane_map_hit >= first_map_hit);
    const bool further = lane_hit ? *lane_hit > *hit : KnotPath(step_.result.trajectory.states).length() > first_stop + 0.5;
    if (further && keeps_road) {
      std::string note = "the plan meets a tracked object at " + seconds_text(kKnotDt * static_cast<double>(*hit)) +
                         ": solved along the route's lane";
      for (const std::string& n : lane_notes)
        if (!n.empty()) note += "; " + n;
      return note;
    }
  }
  restore(std::move(first));
  previous_choice_ = choice_before;
  plan_contact_us_ = contact_before;
  return {};
}

std::string HoplanPlanner::keep_lane_for_traffic(const sim::PlannerInput& in, double speed_bound, double lane_arc, std::string& fallback) {
  const scene::EgoState& ego = in.ego();
  const LaneChangeGapRule& rule = config_.lane_change_gap_rule;
  const auto& knots = step_.result.trajectory.states;
  const int side = lane_departure(route_.path(), lane_arc, ego.rear_axle, knots, kKnotDt, rule);
  if (side == 0) return {};
  std::string why;
  if (const auto conflict = vehicle_in_the_way(route_.path(), lane_arc, ego.vx, side, others_, rule)) {
    lane_refusal_ = {in.time_us, side};
    why = "lane change refused (" + describe(*conflict) + ")";
  } else if (refusal_holds(lane_refusal_, side, in.time_us, rule)) {
    why = "lane change refused (held, " + seconds_text(1e-6 * static_cast<double>(in.time_us - lane_refusal_.time_us)) + " after the last refusal)";
  } else {
    return {};
  }
  // The lane alone, without the map's points: the heatmap is the network's wish for the
  // other lane, and the collision term steers round what is ahead in this one, into the
  // other lane again. What is ahead is left to the speed rules and the stop checks. When
  // the first solve failed, its braking plan still leaves the lane: the lane's solve, an
  // easier problem, replaces it when it solves.
  std::string failed;
  FirstSolve first = solve_on_lane_aside(ego, speed_bound, lane_arc, false, failed);
  if (failed.empty()) {
    if (!fallback.empty()) why = std::exchange(fallback, {}) + "; " + why;
    return why + ": solved along the ego's lane";
  }
  restore(std::move(first));
  return why + ", but the solve along the ego's lane failed (" + failed + "): the plan kept";
}

std::string HoplanPlanner::drive_at_idm_speed(const sim::PlannerInput& in, double speed_bound, double lane_arc) {
  const scene::EgoState& ego = in.ego();
  drive::IdmParameters idm = config_.idm;
  const scene::Path& lane = route_.path();
  const double curve = config_.curve_speed ? drive::curve_speed_limit(lane, lane_arc, config_.curve_lat_accel, config_.curve_decel, 80.0) : INFINITY;
  idm.target_velocity = std::min(speed_bound, curve);
  const auto& knots = step_.result.trajectory.states;
  const drive::IdmProfile prof = drive::idm_profile(lane, lane_arc, std::max(0.0, ego.vx), drive::objects_within(others_, ego.rear_axle.point(), 40.0),
                                      drive::red_stop_arcs(lane, in.traffic_lights), idm, kKnotDt, static_cast<int>(knots.size()) - 1);
  const double length = KnotPath(knots).length();
  // Faster than the curves ahead allow: the ego is above the speed from which it can
  // still brake for them, and the plan runs further than the IDM that slows for them.
  const bool too_fast = curve < ego.vx && prof.arc.back() < length - config_.idm_speed_margin;
  if (prof.arc.back() <= length + config_.idm_speed_margin && !too_fast) return {};
  step_.result.trajectory = retime_along(step_.result.trajectory, lane, ego.rear_axle, prof, kKnotDt);
  char text[160];
  std::snprintf(text, sizeof text, "%s (%.0f m vs %.0f m in 8 s): its path at the IDM's speed", too_fast ? "faster than the curve ahead allows" : "slower than the IDM",
                length, prof.arc.back());
  if (too_fast) std::snprintf(text + std::strlen(text), sizeof text - std::strlen(text), " (%.1f m/s here)", curve);
  return text;
}

void HoplanPlanner::follow_the_lead(const sim::PlannerInput& in, double speed_bound) {
  const auto lead = lead_on_plan(in.ego().rear_axle, step_.result.trajectory.states, others_, config_.lead_rule);
  if (!lead) return;
  drive::IdmParameters idm = config_.idm;
  idm.target_velocity = speed_bound;  // free road: the speed limit; the plan caps it
  step_.result.trajectory = follow_lead(step_.result.trajectory, *lead, idm, kKnotDt, in.ego().ax, config_.follow_jerk);
}

std::string HoplanPlanner::choose_the_speed(const sim::PlannerInput& in, double speed_bound) {
  const scene::EgoState& ego = in.ego();
  const auto lead = lead_on_plan(ego.rear_axle, step_.result.trajectory.states, others_, config_.lead_rule);
  // A sideways candidate must keep the road over the scored horizon (the map check's
  // knots 1..horizon); beyond it the next steps plan again.
  const std::size_t scored_knots = static_cast<std::size_t>(std::lround(config_.speed_choice_config.horizon / kKnotDt)) + 1;
  PathOnRoad on_road;
  if (config_.lateral_choice) on_road = [&](const solver::Trajectory& t) { return map_hit(t.states, scored_knots) == 0; };
  previous_choice_.hold_offset = 1e-6 * static_cast<double>(in.time_us - plan_contact_us_) < config_.speed_choice_config.offset_hold;
  const SpeedChoice choice = choose_speed(step_.result.trajectory, ego.rear_axle, ego.ax, others_, lead ? &*lead : nullptr, config_.idm,
                                          speed_bound, kKnotDt, config_.stop_jerk, config_.speed_choice_config, previous_choice_, on_road);
  previous_choice_.index = choice.chosen;
  previous_choice_.offset = choice.candidates[choice.chosen].offset;
  if (choice.candidates.front().contact) plan_contact_us_ = in.time_us;  // the hold's clock
  if (choice.chosen == 0) return {};
  const SpeedCandidate& plan = choice.candidates.front();
  const SpeedCandidate& best = choice.candidates[choice.chosen];
  step_.result.trajectory = best.plan;
  char text[160];
  std::snprintf(text, sizeof text, "speed choice: %s (score %.2f; the plan %.2f:%s%s%s)", best.name.c_str(), best.score, plan.score,
                plan.contact ? " contact" : "", plan.ttc_ok ? "" : " TTC", plan.comfortable ? "" : " comfort");
  return text;
}

std::string HoplanPlanner::stop_short_of_collision(const sim::PlannerInput& in) {
  const scene::EgoState& ego = in.ego();
  const auto& knots = step_.result.trajectory.states;
  std::size_t hit = map_hit();
  const char* what = "solution in collision";
  double contact = hit > 0 ? KnotPath(knots).arc(hit) : 0.0;
  if (config_.object_check)
    if (const auto o = first_object_contact(ego.rear_axle, knots, others_, kKnotDt, config_.object_check_config); o && (hit == 0 || *o < hit)) {
      hit = *o;
      what = "tracked object ahead";
      contact = first_contact_arc(ego.rear_axle, knots, hit, others_, kKnotDt, config_.object_check_config);
    }
  if (hit == 0) return {};
  const double stop = std::max(0.0, contact - kStopMargin);
  step_.result.trajectory = stop_along(step_.result.trajectory, stop, step_.problem.bounds.acceleration, kKnotDt, ego.ax, config_.stop_jerk);
  return std::string(what) + " at " + seconds_text(kKnotDt * static_cast<double>(hit)) + ": braking to stop " +
         std::to_string(static_cast<int>(std::lround(stop))) + " m along it";
}

std::string HoplanPlanner::stop_while_straddling(const sim::PlannerInput& in, double lane_arc) {
  const scene::EgoState& ego = in.ego();
  const LaneChangeGapRule& rule = config_.lane_change_gap_rule;
  if (!(ego.vx < rule.straddle_speed)) return {};
  const int side = straddled_side(*init_.map, route_.element(), ego.rear_axle);
  if (side == 0) return {};
  const auto conflict = vehicle_in_the_way(route_.path(), lane_arc, ego.vx, side, others_, rule);
  if (!conflict) return {};
  const bool soon = conflict->closing > rule.straddle_closing && (conflict->alongside || conflict->gap < conflict->closing * rule.straddle_time);
  if (!soon) return {};
  step_.result.trajectory = stop_along(step_.result.trajectory, 0.0, step_.problem.bounds.acceleration, kKnotDt, ego.ax, config_.stop_jerk);
  return std::string("across the line into the lane to the ") + (side > 0 ? "left" : "right") + " with " + describe(*conflict) +
         ": stopping until it has passed";
}

std::string HoplanPlanner::stop_short_of_tracked_contact(const sim::PlannerInput& in) {
  const scene::EgoState& ego = in.ego();
  // The plan's stop moves back by what the rollout runs past it, a few times at most: each
  // rollout of a stop plan tells how far past its stop the controller carries the ego.
  std::string note;
  // The plan's own stop: where its path ends until a stop is set here.
  double stop = KnotPath(step_.result.trajectory.states).length();
  for (int attempt = 0; attempt < 3; ++attempt) {
    const sim::Trajectory global = to_global_trajectory(ego.rear_axle, in.time_us, step_.result.trajectory, kKnotDt);
    const auto contact = tracked_contact(ego, global, others_, kKnotDt, config_.object_check_config);
    if (!contact) return note;
    const double overshoot = std::max(0.0, contact->stop - stop);
    const double next = std::max(0.0, contact->arc - kStopMargin - overshoot);
    if (attempt > 0 && next >= stop - 0.05) return note;  // no nearer stop helps
    stop = std::min(next, stop);
    step_.result.trajectory = stop_along(step_.result.trajectory, stop, step_.problem.bounds.acceleration, kKnotDt, ego.ax, config_.stop_jerk);
    note = "tracked rollout meets an object at " + seconds_text(0.1 * contact->step) + ": braking to stop " +
           std::to_string(static_cast<int>(std::lround(stop))) + " m along the plan";
  }
  return note;
}

std::string HoplanPlanner::keep_time_to_collision(const sim::PlannerInput& in) {
  const scene::EgoState& ego = in.ego();
  const scene::Map& map = *init_.map;
  const int states = static_cast<int>(std::lround(config_.ttc_horizon / 0.1));
  std::vector<scene::TrackedObject>& moved = ttc_objects_;
  // The first state (0.1 s steps) at which the plan's ego sees a TTC within the bound; its
  // time, TTC and arc along the plan. None: -1.
  struct Breach {
    int state = -1;
    double ttc = 0.0, arc = 0.0;
  };
  auto first_breach = [&]() {
    const sim::Trajectory global = to_global_trajectory(ego.rear_axle, in.time_us, step_.result.trajectory, kKnotDt);
    const auto& p = global.points();
    double arc = 0.0;
    for (int j = 1; j <= states && j + 1 < static_cast<int>(p.size()); ++j) {
      arc += scene::distance(p[j - 1].rear_axle.point(), p[j].rear_axle.point());
      const double dt = 1e-6 * static_cast<double>(p[j + 1].time_us - p[j - 1].time_us);
      const double speed = scene::distance(p[j - 1].rear_axle.point(), p[j + 1].rear_axle.point()) / dt;
      const double t = 1e-6 * static_cast<double>(p[j].time_us - in.time_us);
      moved.assign(others_.begin(), others_.end());
      for (scene::TrackedObject& o : moved)
        if (scene::is_agent(o.type)) {
          o.center.x += o.vx * t;
          o.center.y += o.vy * t;
        }
      const bool wide = map.in_layer(p[j].rear_axle.point(), scene::Layer::Intersection);
      const double ttc = metrics::frame_time_to_collision(p[j].rear_axle, speed, moved, wide);
      if (ttc <= config_.ttc_bound) return Breach{j, ttc, arc};
    }
    return Breach{};
  };
  Breach breach = first_breach();
  if (breach.state < 0) return {};
  // Brake: first to stop where the breach was, then sooner, at most three times.
  const Breach first = breach;
  double stop = breach.arc;
  for (int attempt = 0; attempt < 3 && breach.state >= 0; ++attempt) {
    stop = attempt == 0 ? std::max(0.0, breach.arc - kStopMargin) : attempt == 1 ? 0.5 * stop : 0.0;
    step_.result.trajectory = stop_along(step_.result.trajectory, stop, step_.problem.bounds.acceleration, kKnotDt, ego.ax, config_.stop_jerk);
    breach = first_breach();
  }
  char text[160];
  std::snprintf(text, sizeof text, "TTC %.1f s at %.1f s ahead: braking to stop %.0f m along the plan%s", first.ttc, 0.1 * first.state, stop,
                breach.state >= 0 ? " (still within the bound)" : "");
  return text;
}

sim::Trajectory HoplanPlanner::compute_trajectory(const sim::PlannerInput& in) {
  if (!init_.map) throw std::logic_error("hoplan planner: compute_trajectory before initialize");
  // Its own context on this thread: another GL planner's may be current here, or none.
  if (device_.uses_gl()) device_.runtime().make_current();
  const scene::Map& map = *init_.map;
  const scene::EgoState& ego = in.ego();
  report_.clear();
  picture_step_ = picture_every_ > 0 && !picture_dir_.empty() && in.iteration % picture_every_ == 0;
  step_problems_.clear();
  auto last = Clock::now();
  auto stage = [&](const char* name) {
    const auto now = Clock::now();
    report_.stage_seconds.emplace_back(name, std::chrono::duration<double>(now - last).count());
    if (stage_observer_) stage_observer_(name);
    last = Clock::now();
  };
  // 1. features (on GL drawn into the network's input buffer; read back for a picture only)
  history_feature_input(in, init_.route_roadblock_ids, frames_, fin_);
  const features::FeatureInput& fin = fin_;
  const bool on_gl = device_.uses_gl();
  const kernels::GridSpec& grid = config_.collision.grid;
  if (config_.drop_overlapping) agents_clear_of_ego(ego.rear_axle, in.objects(), others_);
  else others_.assign(in.objects().begin(), in.objects().end());
  if (on_gl) {
    // Every raster of the step that depends on the scene only goes up in one upload: the
    // features', and the non-drivable map's (drawn after the network, in step 3).
    raster_.clear_staged();
    const std::size_t features_index = features_.stage(map, fin, raster_);
    if (config_.post_solver) {
      non_drivable_rasters(config_.tracked_occupancy, others_, in.objects(), ego.rear_axle, map, fin, grid, network_.config().steps, kKnotDt,
                           scene_, [&](NonDrivableRaster which, int channels, kernels::Coverage coverage) {
                             const std::size_t index = channels == 1 ? collision::stage_plane(raster_, scene_, grid, coverage)
                                                                     : raster_.stage(scene_, grid, channels, coverage);
                             (which == NonDrivableRaster::Tracked ? staged_.tracked
                              : which == NonDrivableRaster::Drivable ? staged_.drivable
                                                                     : staged_.statics) = index;
                           });
    }
    raster_.send_staged();
    gl::GpuTensor& input = network_.device_input({1, features::kRasterChannels, kernels::kRasterGrid.rows, kernels::kRasterGrid.cols});
    features_.draw_staged(raster_, features_index, fin, input);
    step_.raster.resize(input.shape);
    if (read_maps()) input.download_f32(step_.raster.data());
  } else {
    features_.build(map, fin, step_.raster);
  }
  stage("features");
  // 2. network (on GL the heatmap and the occupancy stay where they lie, read back for a
  // picture only)
  network_.set_download_heatmap(!on_gl || read_maps());
  network_.set_download_occupancy(!on_gl || read_maps());
  outputs_ = on_gl ? &network_.forward_resident() : &network_.forward(step_.raster);
  decode_trajectory(outputs_->trajectory, step_.tau);
  stage("network");
  if (!config_.post_solver) {
    // Table 1's rows before "+ post-solver": tau^ is the plan, nothing after the network.
    step_.result = {};
    step_.result.status = solver::Status::Solved;
    step_.result.message = "tau^ as the plan (post_solver=0)";
    step_.result.trajectory = tau_as_plan(ego, step_.tau, kKnotDt);
    sim::Trajectory out = to_global_trajectory(ego.rear_axle, in.time_us, step_.result.trajectory, kKnotDt);
    stage("trajectory");
    return out;
  }
  // 3. the non-drivable map's terms on the collision grid (others_, the agents the rules
  // see, were taken before the features)
  const int steps = outputs_->occupancy.shape()[1];
  agent_shape_ = {1, steps, grid.rows, grid.cols};
  const Shape plane{1, 1, grid.rows, grid.cols};
  const kernels::GridOffset offset = kernels::grid_offset(kernels::kRasterGrid, grid);
  // Each raster drawn where the next op reads it: on GL into collision_ops' resident inputs
  // (nothing comes back; their primitives went up with the features'), on the CPU into the
  // step's tensors. Planes take every primitive on channel 0.
  ops::CollisionOps::Resident& resident = collision_ops_.resident();
  const float cut = std::max(0.0f, config_.occupancy_cut);
  if (on_gl) {
    if (steps != network_.config().steps)
      throw std::logic_error("hoplan planner: the occupancy head has " + std::to_string(steps) + " steps, the network's config " +
                             std::to_string(network_.config().steps));
    if (config_.tracked_occupancy) raster_.draw_staged(staged_.tracked, resident.tracked);
    collision_ops_.place_resident(network_.gpu_occupancy().buffer, network_.gpu_occupancy().shape, offset, cut, config_.tracked_occupancy,
                                  agent_shape_);
    raster_.draw_staged(staged_.drivable, resident.drivable);
    raster_.draw_staged(staged_.statics, resident.static_occupancy);
  } else {
    non_drivable_rasters(config_.tracked_occupancy, others_, in.objects(), ego.rear_axle, map, fin, grid, steps, kKnotDt, scene_,
                         [&](NonDrivableRaster which, int channels, kernels::Coverage coverage) {
                           Tensor& out = which == NonDrivableRaster::Tracked ? step_.tracked
                                         : which == NonDrivableRaster::Drivable ? step_.drivable
                                                                                : step_.statics;
                           if (channels == 1) collision::rasterize_plane(raster_, scene_, grid, out, coverage);
                           else raster_.run(scene_, grid, channels, coverage, out);
                         });
    step_.agent.resize(agent_shape_);
    collision_ops_.place_occupancy(outputs_->occupancy, offset, cut, config_.tracked_occupancy ? &step_.tracked : nullptr, step_.agent);
  }
  // The map's static part (not drivable, static objects), for the stop check without the
  // agents: eq. 1's merge with no agent term (on GL merged there, one plane read back).
  if (!config_.map_check_agents) {
    if (on_gl) {
      collision_ops_.resident_static_map(plane, static_nd_, true);  // read back with the collision points (step 4-5)
    } else {
      if (static_nd_.shape() != plane) no_agents_ = static_nd_ = Tensor(plane, 0.0f);
      const Tensor& none = no_agents_;
      kernels::merge_occupancy_cpu(none.view(), std::as_const(step_.statics).view(), std::as_const(step_.drivable).view(), static_nd_.view());
    }
  }
  stage("non_drivable");
  // 4-5. the collision map by the group convolution, and the points
  build_map(step_.tau);
  stage("collision_map");
  // 6. post-solver, then hoplan's longitudinal rules (each named in the step record when it
  // acts) and the stop checks
  const double speed_bound = lane_speed_bound(map, ego, init_.route_roadblock_ids);
  std::string fallback = solve_along(step_.tau, ego, speed_bound);
  const std::optional<double> lane_arc = route_arc(map, ego.rear_axle);
  std::vector<std::string> notes;
  if (fallback.empty() && config_.route_reference && lane_arc) notes.push_back(solve_on_lane(ego, speed_bound, *lane_arc));
  // The lane is kept for traffic also when the solve failed and its fallback brakes along
  // tau^ (or stopped at a feasible iterate): that plan may leave the lane as well.
  const bool solver_plan = fallback.empty() || step_.result.status == solver::Status::Fallback || step_.result.status == solver::Status::BestIterate;
  if (solver_plan && config_.lane_change_gap && lane_arc) notes.push_back(keep_lane_for_traffic(in, speed_bound, *lane_arc, fallback));
  if (fallback.empty()) apply_speed_rules(in, speed_bound, lane_arc, notes);
  if (fallback.empty() && config_.route_reference && config_.lane_past_objects && config_.object_check && lane_arc)
    notes.push_back(pass_along_the_lane(in, speed_bound, *lane_arc));
  if (fallback.empty() && config_.straddle_stop && lane_arc) notes.push_back(stop_while_straddling(in, *lane_arc));
  if (fallback.empty()) fallback = stop_short_of_collision(in);
  if (config_.object_check && config_.tracked_check) notes.push_back(stop_short_of_tracked_contact(in));
  if (config_.ttc_guard) notes.push_back(keep_time_to_collision(in));
  notes.push_back(fallback);
  for (const std::string& n : notes)
    if (!n.empty()) report_.fallback += (report_.fallback.empty() ? "" : "; ") + n;
  stage("post_solver");
  // 7. global frame, 0.1 s
  sim::Trajectory out = to_global_trajectory(ego.rear_axle, in.time_us, step_.result.trajectory, kKnotDt);
  stage("trajectory");
  if (picture_step_) {  // after the timed stages
    std::filesystem::create_directories(picture_dir_);
    const std::string step_name = picture_dir_ + "/step_" + std::to_string(in.iteration);
    report::write_png(step_name + ".png", step_picture());
    for (std::size_t j = 0; j < step_problems_.size(); ++j)
      solver::write_json(step_name + "_solve_" + std::to_string(j) + ".json", solver::problem_to_json(step_problems_[j], config_.solver));
  }
  return out;
}

report::RgbImage HoplanPlanner::step_picture() const {
  if (!step_.map.maps_on_host)
    throw std::logic_error("hoplan planner: step_picture on a GL step whose maps stayed on the device (keep_maps_on_host or a picture step)");
  report::PlannerStepView v;
  v.raster = &step_.raster;
  v.raster_grid = kernels::kRasterGrid;
  v.non_drivable = &step_.map.non_drivable;
  v.overlap = &step_.map.overlap;
  v.collision_grid = config_.collision.grid;
  v.collision_threshold = config_.collision.collision_threshold;
  v.heatmap = &outputs_->heatmap;
  v.heatmap_grid = config_.collision.heatmap_grid;
  v.tau = step_.tau;
  v.plan = step_.result.trajectory.states;
  return report::planner_step_picture(v);
}

void apply_planner_option(HoplanPlannerConfig& c, const std::string& option) {
  const auto eq = option.find('=');
  if (eq == std::string::npos || eq == 0) throw std::invalid_argument("planner option '" + option + "': expected KEY=VALUE");
  const std::string key = option.substr(0, eq), text = option.substr(eq + 1);
  if (key == "linear_solver") {  // the one option that takes a word
    if (text != "envelope" && text != "mumps")
      throw std::invalid_argument("planner option 'linear_solver': envelope or mumps, got '" + text + "'");
    c.solver.linear_solver = text == "envelope" ? solver::LinearSolver::Envelope : solver::LinearSolver::Mumps;
    return;
  }
  double value = 0.0;
  std::size_t used = 0;
  try {
    value = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size() || !std::isfinite(value) || value < 0.0)
    throw std::invalid_argument("planner option '" + key + "': '" + text + "' is not a finite number >= 0");
  solver::Weights& w = c.weights;
  const std::pair<const char*, double*> weights[] = {
      {"imitation", &w.imitation},       {"heading", &w.heading},
      {"jerk", &w.jerk},                 {"curvature", &w.curvature},
      {"curvature_rate", &w.curvature_rate}, {"acceleration", &w.acceleration},
      {"lateral_accel", &w.lateral_accel},   {"collision", &w.collision},
      {"heatmap", &w.heatmap},           {"sigma_collision", &w.sigma_collision},
      {"sigma_heatmap", &w.sigma_heatmap}, {"time_limit", &c.solver.time_limit}};
  for (const auto& [name, field] : weights)
    if (key == name) {
      if ((key == "sigma_collision" || key == "sigma_heatmap" || key == "time_limit") && value <= 0.0)
        throw std::invalid_argument("planner option '" + key + "' must be > 0");
      *field = value;
      return;
    }
  if (key == "object_horizon") {
    if (value != std::floor(value) || value < 1 || value > 16)
      throw std::invalid_argument("planner option 'object_horizon': knots in [1, 16], got '" + text + "'");
    c.object_check_config.horizon = static_cast<int>(value);
    return;
  }
  if (key == "object_front" || key == "object_side") {
    if (value > 5.0) throw std::invalid_argument("planner option '" + key + "': metres in [0, 5], got '" + text + "'");
    (key == "object_front" ? c.object_check_config.front : c.object_check_config.side) = value;
    return;
  }
  const std::pair<const char*, bool*> switches[] = {{"post_solver", &c.post_solver},
                                                     {"follow_leads", &c.follow_leads},
                                                     {"route_reference", &c.route_reference},
                                                     {"lane_past_objects", &c.lane_past_objects},
                                                     {"lane_change_gap", &c.lane_change_gap},
                                                     {"idm_speed", &c.idm_speed},
                                                     {"map_check_agents", &c.map_check_agents},
                                                     {"tracked_occupancy", &c.tracked_occupancy},
                                                     {"object_check", &c.object_check},
                                                     {"tracked_check", &c.tracked_check},
                                                     {"pedestrian_swept", &c.object_check_config.pedestrian_swept},
                                                     {"curve_speed", &c.curve_speed},
                                                     {"straddle_stop", &c.straddle_stop},
                                                     {"ttc_guard", &c.ttc_guard},
                                                     {"speed_choice", &c.speed_choice},
                                                     {"lateral_choice", &c.lateral_choice},
                                                     {"drop_overlapping", &c.drop_overlapping},
                                                     {"step_problems", &c.step_problems}};
  for (const auto& [name, field] : switches)
    if (key == name) {
      if (value != 0.0 && value != 1.0) throw std::invalid_argument("planner option '" + key + "': 0 or 1, got '" + text + "'");
      *field = value == 1.0;
      return;
    }
  const std::pair<const char*, double*> lane_gap[] = {{"lane_gap_time", &c.lane_change_gap_rule.gap_time},
                                                       {"lane_gap_near", &c.lane_change_gap_rule.near_behind},
                                                       {"lane_gap_crossing", &c.lane_change_gap_rule.crossing_distance},
                                                       {"lane_gap_hold", &c.lane_change_gap_rule.hold},
                                                       {"straddle_speed", &c.lane_change_gap_rule.straddle_speed},
                                                       {"straddle_time", &c.lane_change_gap_rule.straddle_time},
                                                       {"straddle_closing", &c.lane_change_gap_rule.straddle_closing}};
  for (const auto& [name, field] : lane_gap)
    if (key == name) {
      if (value > 1000.0) throw std::invalid_argument("planner option '" + key + "': in [0, 1000], got '" + text + "'");
      *field = value;
      return;
    }
  if (key == "ttc_horizon" || key == "ttc_bound") {
    if (value > 3.0) throw std::invalid_argument("planner option '" + key + "': seconds in [0, 3], got '" + text + "'");
    (key == "ttc_horizon" ? c.ttc_horizon : c.ttc_bound) = value;
    return;
  }
  if (key == "curve_lat_accel" || key == "curve_decel") {
    if (!(value > 0.0) || value > 20.0) throw std::invalid_argument("planner option '" + key + "': m/s^2 in (0, 20], got '" + text + "'");
    (key == "curve_lat_accel" ? c.curve_lat_accel : c.curve_decel) = value;
    return;
  }
  if (key == "idm_speed_margin") {
    if (value > 100.0) throw std::invalid_argument("planner option 'idm_speed_margin': metres in [0, 100], got '" + text + "'");
    c.idm_speed_margin = value;
    return;
  }
  if (key == "idm_headway" || key == "idm_min_gap" || key == "follow_jerk" || key == "stop_jerk") {
    if (value > 100.0) throw std::invalid_argument("planner option '" + key + "': in [0, 100], got '" + text + "'");
    const bool jerk = key == "follow_jerk" || key == "stop_jerk";
    (key == "idm_headway" ? c.idm.headway : key == "idm_min_gap" ? c.idm.min_gap : key == "follow_jerk" ? c.follow_jerk : c.stop_jerk) =
        jerk && value == 0.0 ? INFINITY : value;
    return;
  }
  if (key == "random_weights") {  // a network preset timed without trained weights (e.g. hoplan-r50)
    if (value != std::floor(value) || value > 4294967295.0)
      throw std::invalid_argument("planner option 'random_weights': a seed, a whole number in [0, 2^32), got '" + text + "'");
    c.random_seed = static_cast<std::uint32_t>(value);
    return;
  }
  if (key == "collision_points" || key == "heatmap_points") {
    if (value != std::floor(value) || value < 1 || value > 4096)
      throw std::invalid_argument("planner option '" + key + "': a whole number in [1, 4096], got '" + text + "'");
    (key == "collision_points" ? c.collision.collision_points : c.collision.heatmap_points) = static_cast<int>(value);
    return;
  }
  if (key == "collision_threshold" || key == "occupancy_cut") {
    if (value > 1.0) throw std::invalid_argument("planner option '" + key + "': a fraction in [0, 1], got '" + text + "'");
    (key == "collision_threshold" ? c.collision.collision_threshold : c.occupancy_cut) = static_cast<float>(value);
    return;
  }
  throw std::invalid_argument("unknown planner option '" + key +
                              "' (imitation, heading, jerk, curvature, curvature_rate, acceleration, lateral_accel, collision, heatmap, "
                              "sigma_collision, sigma_heatmap, time_limit, linear_solver, collision_points, heatmap_points, collision_threshold, "
                              "occupancy_cut, post_solver, step_problems, random_weights, object_check, tracked_check, pedestrian_swept, straddle_stop, ttc_guard, ttc_horizon, ttc_bound, object_horizon, object_front, object_side, tracked_occupancy, follow_leads, route_reference, lane_change_gap, lane_gap_time, lane_gap_near, lane_gap_crossing, lane_gap_hold, straddle_speed, straddle_time, straddle_closing, "
                              "speed_choice, lateral_choice, drop_overlapping, idm_speed, idm_speed_margin, curve_speed, curve_lat_accel, curve_decel, map_check_agents, idm_headway, idm_min_gap, follow_jerk, stop_jerk)");
}

std::unique_ptr<sim::Planner> make_hoplan(const sim::PlannerSettings& settings) {
  HoplanPlannerConfig c;
  c.settings = settings;
  for (const auto& o : settings.options) apply_planner_option(c, o);
  return std::make_unique<HoplanPlanner>(std::move(c));
}

}  // namespace hoplan::planners
