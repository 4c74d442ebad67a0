#include <cstdio>
#include <cstdlib>
#include "host/metrics/metrics.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <set>
#include <span>
#include <stdexcept>

#include "host/metrics/route_detail.h"
#include "host/metrics/savgol.h"
#include "host/scene/vehicle.h"

namespace hoplan::metrics {

using scene::Point;
using namespace detail;

double MetricResult::statistic(const std::string& key) const {
  for (const auto& [k, v] : statistics)
    if (k == key) return v;
  throw std::out_of_range("metric " + name + " has no statistic " + key);
}

const MetricResult& ScenarioMetrics::metric(const std::string& name) const {
  for (const auto& m : metrics)
    if (m.name == name) return m;
  throw std::out_of_range("no metric " + name);
}

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

struct Frames {
  std::vector<scene::EgoState> ego;
  std::vector<std::vector<scene::TrackedObject>> objects;
  std::vector<double> t;  // seconds
  std::vector<std::int64_t> t_us;
  std::vector<Point> centers;
  std::vector<std::array<Point, 4>> corners;
};

Frames frames_of(const sim::SimulationHistory& h) {
  Frames f;
  for (const auto& s : h.samples) {
    f.ego.push_back(s.ego);
    f.objects.push_back(s.objects);
    f.t_us.push_back(s.ego.timestamp_us);
    f.t.push_back(static_cast<double>(s.ego.timestamp_us) * 1e-6);
    f.centers.push_back(scene::center_of(s.ego.rear_axle));
    f.corners.push_back(scene::footprint(s.ego.rear_axle));
  }
  return f;
}


// ---------------------------------------------------------------- comfort
struct Bounded {
  const char* name;
  const char* stat;
  std::vector<double> values;
  double lo, hi;
};

MetricResult within_bound(const Bounded& b) {
  MetricResult r{b.name, std::nullopt, {}};
  const auto& v = b.values;
  const double mx = *std::max_element(v.begin(), v.end()), mn = *std::min_element(v.begin(), v.end());
  const double avg = std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
  bool ok = true;
  for (double x : v) ok = ok && x > b.lo && x < b.hi;
  const std::string s = b.stat;
  r.statistics = {{"max_" + s, mx}, {"min_" + s, mn}, {"avg_" + s, avg}, {"p90_" + s, percentile(v, 90.0)},
                  {"abs_" + s + "_within_bounds", ok ? 1.0 : 0.0}};
  return r;
}

std::vector<MetricResult> comfort(const Frames& f) {
  const int n = static_cast<int>(f.ego.size());
  const double d = scene::kPacifica.center_offset();
  std::vector<double> lon(static_cast<size_t>(n)), lat(static_cast<size_t>(n)), mag(static_cast<size_t>(n)), heading(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    const auto& e = f.ego[static_cast<size_t>(i)];
    // center_acceleration_2d: the rear-axle acceleration plus d (omega^2 + alpha) along x.
    lon[static_cast<size_t>(i)] = e.ax + d * (e.yaw_rate * e.yaw_rate + e.yaw_acceleration);
    lat[static_cast<size_t>(i)] = e.ay;
    mag[static_cast<size_t>(i)] = std::hypot(e.ax, e.ay);
    heading[static_cast<size_t>(i)] = i == 0 ? e.rear_axle.heading : heading[static_cast<size_t>(i - 1)] + scene::wrap_angle(e.rear_axle.heading - heading[static_cast<size_t>(i - 1)]);
  }
  auto smooth = [&](const std::vector<double>& x) {
    auto y = savgol_filter(x, std::min(8, n), 2);
    for (double& v : y) v = round_to(v, 8);
    return y;
  };
  auto deriv = [&](const std::vector<double>& x, int window, int order, int k) {
    auto y = approximate_derivatives(x, f.t, window, order, k);
    for (double& v : y) v = round_to(v, 8);
    return y;
  };
  const auto a_lon = smooth(lon), a_lat = smooth(lat), a_mag = smooth(mag);
  std::vector<MetricResult> out;
  out.push_back(within_bound({"ego_jerk", "ego_jerk", deriv(a_mag, 15, 2, 1), -8.37, 8.37}));
  out.push_back(within_bound({"ego_lat_acceleration", "ego_lat_acceleration", a_lat, -4.89, 4.89}));
  out.push_back(within_bound({"ego_lon_acceleration", "ego_lon_acceleration", a_lon, -4.05, 2.40}));
  out.push_back(within_bound({"ego_lon_jerk", "ego_lon_jerk", deriv(a_lon, 15, 2, 1), -4.13, 4.13}));
  // The yaw signals use the devkit's approximate_derivatives default window of 5.
  out.push_back(within_bound({"ego_yaw_acceleration", "ego_yaw_acceleration", deriv(heading, 5, 3, 2), -1.93, 1.93}));
  out.push_back(within_bound({"ego_yaw_rate", "ego_yaw_rate", deriv(heading, 5, 2, 1), -0.95, 0.95}));
  return out;
}

// ---------------------------------------------------------------- collisions
enum class CollisionType { StoppedEgo, StoppedTrack, ActiveFront, ActiveRear, ActiveLateral };

bool segment_hits_box(Point a, Point b, const std::array<Point, 4>& box) {
  if (scene::contains(box, a) || scene::contains(box, b)) return true;
  for (int i = 0; i < 4; ++i) {
    const Point c = box[static_cast<size_t>(i)], d = box[static_cast<size_t>((i + 1) % 4)];
    const double d1 = scene::cross(b - a, c - a), d2 = scene::cross(b - a, d - a);
    const double d3 = scene::cross(d - c, a - c), d4 = scene::cross(d - c, b - c);
    if (((d1 >= 0) != (d2 >= 0) || d1 == 0 || d2 == 0) && ((d3 >= 0) != (d4 >= 0) || d3 == 0 || d4 == 0) &&
        std::min(a.x, b.x) <= std::max(c.x, d.x) + 1e-12 && std::min(c.x, d.x) <= std::max(a.x, b.x) + 1e-12 &&
        std::min(a.y, b.y) <= std::max(c.y, d.y) + 1e-12 && std::min(c.y, d.y) <= std::max(a.y, b.y) + 1e-12)
      return true;
  }
  return false;
}

double angle_to(const scene::Pose& from, Point to) {
  return std::abs(scene::wrap_angle(std::atan2(to.y - from.y, to.x - from.x) - from.heading));
}

bool is_vru(scene::ObjectType t) { return t == scene::ObjectType::Pedestrian || t == scene::ObjectType::Bicycle; }

struct Collisions {
  std::set<int> at_fault_frames;
  std::vector<std::pair<int, std::string>> all;  // (frame, track) for every first collision
  int vru = 0, vehicle = 0, object = 0;
};

Collisions collisions(const Frames& f, const std::set<std::int64_t>& in_common) {
  Collisions c;
  std::set<std::string> seen;
  for (size_t k = 0; k < f.ego.size(); ++k) {
    const auto& e = f.ego[k];
    const auto& box = f.corners[k];
    const double ego_speed = e.speed();
    for (const auto& o : f.objects[k]) {
      if (seen.count(o.track_token)) continue;
      const auto ob = o.corners();
      if (!scene::boxes_overlap(box, ob)) continue;
      seen.insert(o.track_token);
      c.all.push_back({static_cast<int>(k), o.track_token});
      CollisionType type;
      const bool track_stopped = !scene::is_agent(o.type) || o.speed() <= 0.05;
      if (ego_speed <= 0.05) type = CollisionType::StoppedEgo;
      else if (track_stopped) type = CollisionType::StoppedTrack;
      else if (angle_to(e.rear_axle, o.center.point()) > 150.0 * M_PI / 180.0) type = CollisionType::ActiveRear;
      else if (segment_hits_box(f.corners[k][0], f.corners[k][3], ob)) type = CollisionType::ActiveFront;
      else type = CollisionType::ActiveLateral;
      const bool at_fault = type == CollisionType::ActiveFront || type == CollisionType::StoppedTrack ||
                            (type == CollisionType::ActiveLateral && !in_common.count(f.t_us[k]));
      if (std::getenv("HOPLAN_DEBUG_COLLISIONS"))
        std::fprintf(stderr, "collision frame %zu track %s type %d at_fault %d ego_speed %.3f track_speed %.3f angle %.1f\n", k,
                     o.track_token.c_str(), static_cast<int>(type), at_fault ? 1 : 0, ego_speed, o.speed(),
                     angle_to(e.rear_axle, o.center.point()) * 180.0 / M_PI);
      if (!at_fault) continue;
      c.at_fault_frames.insert(static_cast<int>(k));
      if (is_vru(o.type)) ++c.vru;
      else if (o.type == scene::ObjectType::Vehicle) ++c.vehicle;
      else ++c.object;
    }
  }
  return c;
}

// ---------------------------------------------------------------- TTC
constexpr double kMinTtcS = 0.95;  // nuPlan's least_min_ttc
std::array<Point, 4> moved(const std::array<Point, 4>& b, Point d) {
  return {b[0] + d, b[1] + d, b[2] + d, b[3] + d};
}

}  // namespace

double frame_time_to_collision(const scene::Pose& ego, double speed, std::span<const scene::TrackedObject> objects, bool wide,
                               const std::function<bool(const scene::TrackedObject&)>& skip, const scene::TrackedObject** hit) {
  static const std::vector<double> steps = [] {
    std::vector<double> s;
    for (int i = 1; i * 0.1 < 3.0 - 1e-9; ++i) s.push_back(0.1 * i);
    return s;
  }();
  if (speed <= 0.005) return kInf;
  const Point dir{std::cos(ego.heading), std::sin(ego.heading)};
  const auto ebox = scene::footprint(ego);
  // Swept boxes over 3 s.
  const Point ec = scene::center_of(ego);
  const auto ego_swept = scene::box_corners({ec.x + dir.x * speed * 1.5, ec.y + dir.y * speed * 1.5, ego.heading},
                                            scene::kPacifica.length() + speed * 3.0, scene::kPacifica.width);
  struct Track {
    std::array<Point, 4> box;
    Point velocity;
    const scene::TrackedObject* object;
  };
  thread_local std::vector<Track> tracks;
  tracks.clear();
  for (const auto& o : objects) {
    if (skip && skip(o)) continue;
    const double a = angle_to(ego, o.center.point());
    const bool keep = a < 30.0 * M_PI / 180.0 || (a <= 150.0 * M_PI / 180.0 && wide);
    if (!keep) continue;
    const double v = scene::is_agent(o.type) ? o.speed() : 0.0;
    const Point od{std::cos(o.center.heading), std::sin(o.center.heading)};
    const auto swept = scene::box_corners({o.center.x + od.x * v * 1.5, o.center.y + od.y * v * 1.5, o.center.heading},
                                          o.length + v * 3.0, o.width);
    if (!scene::boxes_overlap(ego_swept, swept)) continue;
    tracks.push_back({o.corners(), v * od, &o});
  }
  for (double t : steps) {
    const auto eb = moved(ebox, t * speed * dir);
    for (const auto& tr : tracks)
      if (scene::boxes_overlap(eb, moved(tr.box, t * tr.velocity))) {
        if (hit) *hit = tr.object;
        return t;
      }
  }
  return kInf;
}

namespace {

std::vector<double> time_to_collision(const scene::Map& map, const Frames& f, const Collisions& col,
                                      const std::set<std::int64_t>& in_common) {
  std::vector<double> ttc(f.ego.size(), kInf);
  std::map<std::string, int> collided_at;
  for (const auto& [k, track] : col.all) collided_at.emplace(track, k);
  for (size_t k = 0; k < f.ego.size(); ++k) {
    if (col.at_fault_frames.count(static_cast<int>(k))) {
      ttc[k] = 0.0;
      continue;
    }
    const auto& e = f.ego[k];
    const double speed = e.speed();
    if (speed <= 0.005) continue;
    const bool in_intersection = map.in_layer(e.rear_axle.point(), scene::Layer::Intersection);
    const bool off_common = !in_common.count(f.t_us[k]);
    const auto collided_before = [&](const scene::TrackedObject& o) {
      const auto it = collided_at.find(o.track_token);
      return it != collided_at.end() && it->second <= static_cast<int>(k);
    };
    const scene::TrackedObject* hit = nullptr;
    ttc[k] = frame_time_to_collision(e.rear_axle, speed, f.objects[k], off_common || in_intersection, collided_before, &hit);
    if (hit && ttc[k] <= kMinTtcS && std::getenv("HOPLAN_DEBUG_COLLISIONS"))
      std::fprintf(stderr, "ttc frame %zu track %s t %.1f s ego_speed %.3f track_speed %.3f\n", k, hit->track_token.c_str(), ttc[k], speed,
                   scene::is_agent(hit->type) ? hit->speed() : 0.0);
  }
  return ttc;
}

// ---------------------------------------------------------------- drivable area
std::vector<double> corners_off_drivable(const scene::Map& map, const Frames& f, const std::vector<RouteObjects>& ego_route) {
  std::vector<double> far(f.ego.size(), 0.0);
  for (size_t k = 0; k < f.ego.size(); ++k) {
    for (const Point& c : f.corners[k]) {
      if (!current_route_objects(map, c).empty() || map.in_drivable_area(c)) continue;
      bool near = false;
      if (!ego_route[k].empty() && scene::distance_to_polygon(polygon(map, ego_route[k][0]), c) < 0.3) near = true;
      if (!near && map.distance_to_drivable_area(c, 1.0) < 0.3) near = true;
      if (!near) far[k] = 1.0;
    }
  }
  return far;
}

// ---------------------------------------------------------------- driving direction
double worst_backward_progress(const scene::Map& map, const Frames& f, const std::vector<RouteObjects>& ego_route) {
  const size_t n = f.ego.size();
  std::vector<double> progress(n, 0.0);
  double prev_arc = 0.0;
  std::optional<RouteObject> prev_obj;
  for (size_t k = 0; k < n; ++k) {
    if (ego_route[k].empty()) {
      prev_obj.reset();
      continue;
    }
    const RouteObject obj = ego_route[k][0];
    const double arc = scene::project(baseline(map, obj), f.centers[k]).arc;
    if (prev_obj && *prev_obj == obj && arc != 0.0) progress[k] = arc - prev_arc;
    if (progress[k] < -0.05 && std::getenv("HOPLAN_DEBUG_COLLISIONS"))
      std::fprintf(stderr, "backward frame %zu %s %lld progress %.3f m\n", k, obj.connector ? "connector" : "lane", static_cast<long long>(obj.id), progress[k]);
    prev_arc = arc;
    prev_obj = obj;
  }
  double mean_dt = 0.0;
  for (size_t k = 1; k < n; ++k) mean_dt += static_cast<double>(f.t_us[k] - f.t_us[k - 1]);
  mean_dt /= static_cast<double>(n - 1);
  const int horizon = static_cast<int>(1e6 / mean_dt);
  double worst = 0.0;
  for (size_t k = 0; k < n; ++k) {
    double s = 0.0;
    for (size_t j = k >= static_cast<size_t>(horizon) ? k - static_cast<size_t>(horizon) : 0; j <= k; ++j) s += progress[j];
    worst = std::min(worst, s);
  }
  return worst;
}

// ---------------------------------------------------------------- speed limit
std::vector<double> speed_limits(const scene::Map& map, const std::vector<RouteObjects>& ego_route) {
  std::vector<double> out(ego_route.size(), NAN);
  for (size_t k = 0; k < ego_route.size(); ++k) {
    const auto& r = ego_route[k];
    if (r.empty()) continue;
    if (!r[0].connector) {
      const auto* l = map.lane(r[0].id);
      if (l && l->speed_limit && *l->speed_limit > 0.0) out[k] = *l->speed_limit;
      continue;
    }
    double lim = 0.0;
    bool missing = false;
    for (const auto& o : r) {
      const auto* c = map.lane_connector(o.id);
      if (!c) continue;
      for (scene::MapId lid : {c->from_lane, c->to_lane}) {
        const auto* l = map.lane(lid);
        if (!l || !l->speed_limit || *l->speed_limit <= 0.0) missing = true;
        else lim = std::max(lim, *l->speed_limit);
      }
    }
    if (!missing && lim > 0.0) out[k] = lim;
  }
  return out;
}

std::vector<Point> centers_of(const std::vector<scene::Frame>& frames) {
  std::vector<Point> c;
  for (const auto& f : frames) c.push_back(scene::center_of(f.ego.rear_axle));
  return c;
}

}  // namespace

namespace {

// ---------------------------------------------------------------- the scored metrics
// Each of nuPlan's closed-loop scored metrics as its own function, its thresholds named
// beside it (the devkit's metric configs), and how the aggregator counts it (ScoreRole).
struct ScoreRole {
  const char* name;
  bool multiplier;  // multiplies the scenario score; else a weighted term
  double weight;    // of the weighted average (multipliers: unused)
};

// ego_progress_along_expert_route: the ego's progress along the expert's route over the
// expert's, each at least kMinProgressM, 0 once the ego has gone more than that backwards.
constexpr double kMinProgressM = 2.0;
constexpr ScoreRole kProgressRole{"ego_progress_along_expert_route", false, 5.0};
MetricResult progress_metric(const scene::Map& map, const scene::Scenario& s, const Frames& f) {
  const auto expert_centers = centers_of(s.frames);
  const auto expert_route = get_route(map, expert_centers);
  std::vector<RouteObjects> simplified;
  for (const auto& r : expert_route) {
    if (r.empty()) continue;
    if (simplified.empty()) {
      simplified.push_back(r);
      continue;
    }
    bool repeated = false;
    for (const auto& o : simplified.back()) repeated = repeated || has(r, o);
    if (!repeated) simplified.push_back(r);
  }
  double ratio = 1.0, ego_total = 0.0, expert_total = 0.0;
  if (!simplified.empty()) {
    const auto ego_p = progress_along_route(map, simplified, f.centers);
    const auto exp_p = progress_along_route(map, simplified, expert_centers);
    ego_total = std::accumulate(ego_p.begin(), ego_p.end(), 0.0);
    expert_total = std::accumulate(exp_p.begin(), exp_p.end(), 0.0);
    ratio = ego_total < -kMinProgressM ? 0.0 : std::min(1.0, std::max(ego_total, kMinProgressM) / std::max(expert_total, kMinProgressM));
  }
  return {kProgressRole.name,
          ratio,
          {{"expert_total_progress_along_route", expert_total},
           {"ego_total_progress_along_route", ego_total},
           {"ego_expert_progress_along_route_ratio", ratio}}};
}

// drivable_area_compliance: no corner farther off the drivable area than its tolerance.
constexpr ScoreRole kDrivableRole{"drivable_area_compliance", true, 0.0};
MetricResult drivable_metric(const std::vector<double>& far) {
  const bool drivable = std::all_of(far.begin(), far.end(), [](double v) { return v == 0.0; });
  return {kDrivableRole.name, drivable ? 1.0 : 0.0, {{"drivable_area_compliance", drivable ? 1.0 : 0.0}}};
}

// no_ego_at_fault_collisions: 1 - n / (allowed + 1) per class, multiplied.
constexpr double kAllowedVruCollisions = 0.0, kAllowedVehicleCollisions = 0.0, kAllowedObjectCollisions = 1.0;
constexpr ScoreRole kCollisionRole{"no_ego_at_fault_collisions", true, 0.0};
MetricResult collision_metric(const Collisions& col) {
  auto term = [](int n, double allowed) { return std::max(0.0, 1.0 - n / (allowed + 1.0)); };
  const double score = term(col.vru, kAllowedVruCollisions) * term(col.vehicle, kAllowedVehicleCollisions) *
                       term(col.object, kAllowedObjectCollisions);
  return {kCollisionRole.name,
          score,
          {{"no_ego_at_fault_collisions", score},
           {"number_of_all_at_fault_collisions", static_cast<double>(col.vru + col.vehicle + col.object)},
           {"number_of_at_fault_collisions_with_VRUs", static_cast<double>(col.vru)},
           {"number_of_at_fault_collisions_with_vehicles", static_cast<double>(col.vehicle)},
           {"number_of_at_fault_collisions_with_objects", static_cast<double>(col.object)}}};
}

// time_to_collision_within_bound: every step's TTC above kMinTtcS.
constexpr ScoreRole kTtcRole{"time_to_collision_within_bound", false, 5.0};
MetricResult ttc_metric(const std::vector<double>& ttc) {
  const double min_ttc = *std::min_element(ttc.begin(), ttc.end());
  const bool ok = std::all_of(ttc.begin(), ttc.end(), [](double v) { return v > kMinTtcS; });
  return {kTtcRole.name, ok ? 1.0 : 0.0, {{"min_time_to_collision", min_ttc}, {"time_to_collision_within_bound", ok ? 1.0 : 0.0}}};
}

// speed_limit_compliance: 1 - the overspeed integrated over time, over kMaxOverspeedMps
// (5 mph) for the whole duration.
constexpr double kMaxOverspeedMps = 2.23;
constexpr ScoreRole kSpeedLimitRole{"speed_limit_compliance", false, 4.0};
MetricResult speed_limit_metric(const Frames& f, const std::vector<double>& limits) {
  const size_t n = f.ego.size();
  double violation = 0.0;
  bool any = false;
  for (size_t k = 0; k < n; ++k)
    if (!std::isnan(limits[k])) {
      const double depth = std::max(0.0, f.ego[k].speed() - limits[k]);
      violation += depth;
      any = any || depth > 0.0;
    }
  const double duration = f.t.back() - f.t.front();
  const double mean_dt = duration / static_cast<double>(n - 1);
  const double sl = any ? std::max(0.0, 1.0 - violation * mean_dt / (kMaxOverspeedMps * duration)) : 1.0;
  return {kSpeedLimitRole.name, sl, {{"speed_limit_compliance", sl}}};
}

// ego_is_comfortable: every comfort signal within its bounds.
constexpr ScoreRole kComfortRole{"ego_is_comfortable", false, 2.0};
MetricResult comfort_metric(const std::vector<MetricResult>& comfort_signals) {
  bool comfortable = true;
  for (const auto& m : comfort_signals) comfortable = comfortable && m.statistics.back().second == 1.0;
  return {kComfortRole.name, comfortable ? 1.0 : 0.0, {{"ego_is_comfortable", comfortable ? 1.0 : 0.0}}};
}

// ego_is_making_progress: the progress ratio at least kMinProgressRatio.
constexpr double kMinProgressRatio = 0.2;
constexpr ScoreRole kMakingProgressRole{"ego_is_making_progress", true, 0.0};
MetricResult making_progress_metric(double progress_ratio) {
  const bool progressing = progress_ratio >= kMinProgressRatio;
  return {kMakingProgressRole.name, progressing ? 1.0 : 0.0, {{"ego_is_making_progress", progressing ? 1.0 : 0.0}}};
}

// driving_direction_compliance: the worst progress against the lane's direction in any
// 1 s window: 1 below kCompliantBackM, 0.5 below kViolationBackM, else 0.
constexpr double kCompliantBackM = 2.0, kViolationBackM = 6.0;
constexpr ScoreRole kDrivingDirectionRole{"driving_direction_compliance", true, 0.0};
MetricResult driving_direction_metric(double worst) {
  const double back = std::abs(worst);
  const double dd = back < kCompliantBackM ? 1.0 : back < kViolationBackM ? 0.5 : 0.0;
  return {kDrivingDirectionRole.name,
          dd,
          {{"driving_direction_compliance_score", dd}, {"min_progress_along_driving_direction_in_1_second_interval", worst}}};
}

// The closed-loop aggregation: the multipliers times the weighted average of the rest.
constexpr ScoreRole kClosedLoopRoles[] = {kProgressRole, kTtcRole,       kSpeedLimitRole,      kComfortRole,
                                          kCollisionRole, kDrivableRole, kMakingProgressRole, kDrivingDirectionRole};
// OLS (open_loop.cpp's metrics): the miss rate multiplies; displacement 1, heading 2.
constexpr ScoreRole kOpenLoopRoles[] = {{"planner_expert_average_l2_error_within_bound", false, 1.0},
                                        {"planner_expert_final_l2_error_within_bound", false, 1.0},
                                        {"planner_expert_average_heading_error_within_bound", false, 2.0},
                                        {"planner_expert_final_heading_error_within_bound", false, 2.0},
                                        {"planner_miss_rate_within_bound", true, 0.0}};

}  // namespace

ScenarioMetrics closed_loop_metrics(const scene::Scenario& s, const scene::Map& map, const sim::SimulationHistory& h) {
  if (h.samples.size() < 2) throw std::invalid_argument("metrics: the history has fewer than 2 samples");
  const Frames f = frames_of(h);
  const size_t n = f.ego.size();
  ScenarioMetrics out;
  const auto ego_route = get_route(map, f.centers);
  const auto common = common_or_connected(map, f.corners);
  std::set<std::int64_t> in_common;
  for (size_t k = 0; k < n; ++k)
    if (common[k] && !common[k]->empty()) in_common.insert(f.t_us[k]);

  // Low level: lane change (not scored), comfort signals.
  {
    int changes = 0;
    for (size_t k = 1; k < n; ++k)
      if (common[k - 1] && !common[k]) ++changes;
    out.metrics.push_back({"ego_lane_change", std::nullopt, {{"number_of_ego_lane_change", static_cast<double>(changes)}}});
  }
  const auto comfort_signals = comfort(f);
  for (const auto& m : comfort_signals) out.metrics.push_back(m);

  const MetricResult progress = progress_metric(map, s, f);
  out.metrics.push_back(progress);
  const auto far = corners_off_drivable(map, f, ego_route);
  out.metrics.push_back(drivable_metric(far));
  const Collisions col = collisions(f, in_common);
  out.metrics.push_back(collision_metric(col));
  const auto ttc = time_to_collision(map, f, col, in_common);
  out.metrics.push_back(ttc_metric(ttc));
  const auto limits = speed_limits(map, ego_route);
  out.metrics.push_back(speed_limit_metric(f, limits));
  out.metrics.push_back(comfort_metric(comfort_signals));
  out.metrics.push_back(making_progress_metric(*progress.score));
  out.metrics.push_back(driving_direction_metric(worst_backward_progress(map, f, ego_route)));

  out.score = aggregate_scenario(sim::Challenge::ClosedLoopNonReactive, out.metrics);
  // Series for reports.
  std::vector<double> t(n), speed(n), a_lon(n);
  for (size_t k = 0; k < n; ++k) t[k] = f.t[k] - f.t[0], speed[k] = f.ego[k].speed(), a_lon[k] = f.ego[k].ax;
  out.series = {{"time_s", t}, {"speed", speed}, {"speed_limit", limits}, {"ttc", ttc}, {"a_lon", a_lon}, {"corner_off_drivable", far}};
  return out;
}

double aggregate_scenario(sim::Challenge c, const std::vector<MetricResult>& metrics) {
  const std::span<const ScoreRole> roles = c == sim::Challenge::OpenLoop ? std::span<const ScoreRole>(kOpenLoopRoles)
                                                                         : std::span<const ScoreRole>(kClosedLoopRoles);
  double factor = 1.0, num = 0.0, den = 0.0;
  for (const auto& m : metrics) {
    if (!m.score) continue;
    const auto it = std::find_if(roles.begin(), roles.end(), [&](const ScoreRole& r) { return m.name == r.name; });
    if (it != roles.end() && it->multiplier) {
      factor *= *m.score;
    } else {
      const double w = it == roles.end() ? 1.0 : it->weight;
      num += w * *m.score;
      den += w;
    }
  }
  return den > 0.0 ? factor * num / den : 0.0;
}

ScenarioMetrics compute_metrics(sim::Challenge c, const scene::Scenario& s, const scene::Map& map, const sim::SimulationHistory& h) {
  return c == sim::Challenge::OpenLoop ? open_loop_metrics(s, map, h) : closed_loop_metrics(s, map, h);
}

}  // namespace hoplan::metrics
