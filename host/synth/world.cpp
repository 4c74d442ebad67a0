#include "host/synth/world.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>
#include <optional>
#include <set>
#include <unordered_map>
#include <stdexcept>

#include "host/scene/vehicle.h"

namespace hoplan::synth {

using scene::MapId;
using scene::Point;
using scene::Pose;

// ---------------------------------------------------------------- lights
scene::LightStatus light_at(const WorldSpec& spec, MapId connector, double t) {
  const auto it = spec.lights.find(connector);
  if (it == spec.lights.end()) return scene::LightStatus::Red;
  for (const LightInterval& iv : it->second)
    if (t >= iv.t0 && t < iv.t1) return iv.status;
  return scene::LightStatus::Red;
}

void add_signal_plan(WorldSpec& spec, const JunctionInfo& j, double offset, std::vector<double> green_s, double duration) {
  if (j.signal_groups.empty()) return;
  green_s.resize(j.signal_groups.size(), green_s.empty() ? 15.0 : green_s.back());
  double cycle = 0.0;
  for (double g : green_s) cycle += g + kYellowS + kAllRedS;
  // Start one cycle early so that t = 0 falls anywhere in the plan.
  for (double c0 = std::fmod(offset, cycle) - cycle; c0 < duration; c0 += cycle) {
    double t = c0;
    for (size_t g = 0; g < j.signal_groups.size(); ++g) {
      for (MapId id : j.signal_groups[g]) {
        auto& v = spec.lights[id];
        v.push_back({t, t + green_s[g], scene::LightStatus::Green});
        v.push_back({t + green_s[g], t + green_s[g] + kYellowS, scene::LightStatus::Yellow});
      }
      t += green_s[g] + kYellowS + kAllRedS;
    }
  }
}

// ---------------------------------------------------------------- simulation
namespace {

double smoothstep5(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
}
double smoothstep5_rate(double x) {
  if (x <= 0.0 || x >= 1.0) return 0.0;
  return 30.0 * x * x * (1.0 - x) * (1.0 - x);
}

// |a - b| < r without a square root (the hot loops' cull).
bool near(Point a, Point b, double r) {
  const Point d = a - b;
  return scene::dot(d, d) < r * r;
}

Point pedestrian_at(const PedestrianSpec& p, double t) {
  if (p.times.empty()) return {};
  if (t <= p.times.front()) return p.points.front();
  for (size_t i = 0; i + 1 < p.times.size(); ++i)
    if (t < p.times[i + 1]) {
      const double u = (t - p.times[i]) / (p.times[i + 1] - p.times[i]);
      return p.points[i] + u * (p.points[i + 1] - p.points[i]);
    }
  return p.points.back();
}

// Lateral extent [lo, hi] of a box relative to a path near arc s.
struct Extent {
  double arc0 = INFINITY, arc1 = -INFINITY, lo = INFINITY, hi = -INFINITY, dist = INFINITY;
};
Extent extent_on(const Path& p, const std::array<Point, 4>& box, double s_hint) {
  Extent e;
  double previous = INFINITY;  // the previous corner's distance
  for (size_t k = 0; k < box.size(); ++k) {
    const Point c = box[k];
    // The previous corner's nearest point lies in the same window, so this corner's
    // nearest is no farther than that point (triangle inequality): a bound that only
    // shortens the search, never changes its answer.
    const double within = k == 0 ? INFINITY : previous + scene::distance(c, box[k - 1]);
    const auto pr = p.project_near(c, s_hint, 10.0, 90.0, within);
    previous = pr.distance;
    e.arc0 = std::min(e.arc0, pr.arc), e.arc1 = std::max(e.arc1, pr.arc);
    e.lo = std::min(e.lo, pr.lateral), e.hi = std::max(e.hi, pr.lateral);
    e.dist = std::min(e.dist, pr.distance);
  }
  return e;
}

}  // namespace

double nudge_room(double lane_width, double width, bool is_ego) {
  const double over_line = 0.5 * lane_width - 0.5 * width + kNudgeOverLine;
  return is_ego ? std::min(over_line, 0.5 * lane_width - kExpertCentreInside) : over_line;
}

double least_blocking_protrusion(double lane_width) { return 0.5 * (lane_width - scene::kPacifica.width) + 0.1; }

double most_passable_protrusion(double lane_width) {
  return 0.5 * lane_width + nudge_room(lane_width, scene::kPacifica.width, true) - (0.5 * scene::kPacifica.width + kExpertPassClearance) - 0.1;
}

namespace {

// How drivers take curves: the expert holds at most 2.3 m/s^2 of lateral acceleration and
// turns its wheels at most 0.25 rad/s (half the rate nuPlan's replaying tracker may use:
// where a turn asks for more, the tracker lags it and runs wide, measured on judge10's
// right turns); agents 2.8 m/s^2 at any rate.
struct Cornering {
  double lat_max, steer_rate_max;
};
Cornering cornering_of(bool is_ego) { return is_ego ? Cornering{2.3, 0.25} : Cornering{2.8, INFINITY}; }

// One stretch of a route without a lane change, with what lies along it.
struct Segment {
  Path path;
  struct Span {
    double a0, a1;
    const scene::Polygon* polygon;
  };
  std::vector<Span> crosswalks;
  struct Connector {
    double a0, a1;
    MapId id;
    bool signalised;
  };
  std::vector<Connector> connectors;
  struct StopSign {
    double arc = 0.0;  // where the path enters the stop line
    MapId connector = 0;
    double waited = 0.0, arrived = -1.0;
    bool served = false, creeping = false;
    double served_at = 0.0;
  };
  std::vector<StopSign> stop_signs;
  std::vector<double> vmax;  // speed cap every 2 m: limits and curvature
  std::vector<double> heading;  // unwrapped path heading every 2 m
  // The most the path's heading turns between arc s and `ahead` metres on (2 m samples).
  double turn_within(double s, double ahead) const {
    const size_t k0 = std::min(heading.size() - 1, static_cast<size_t>(std::max(s, 0.0) / 2.0));
    const size_t k1 = std::min(heading.size() - 1, static_cast<size_t>((std::max(s, 0.0) + ahead) / 2.0) + 1);
    double turn = 0.0;
    for (size_t k = k0; k <= k1; ++k) turn = std::max(turn, std::abs(heading[k] - heading[k0]));
    return turn;
  }
};

struct Driver {
  const VehicleSpec* spec = nullptr;
  std::vector<Segment> segs;
  size_t seg = 0;
  double s = 0.0, v = 0.0, a = 0.0;
  bool gone = false;
  double front = 0.0, center = 0.0, length = 0.0, width = 0.0;
  // Lateral offset from the path: a lane change's decay plus the nudge.
  double lc_from = 0.0, lc_t0 = -1e9, lc_dur = 4.5;
  double nudge = 0.0, nudge_rate = 0.0, nudge_accel = 0.0;
  // Each static object's extent on the current segment's path, once computed (it does not move).
  std::vector<std::optional<Extent>> static_extent;
  // Episode flags for the expert's decision counts.
  bool was_yielding = false, was_nudging = false, was_ped_stopped = false;
  std::set<MapId> yellow_seen;
  // The expert leans into bends: its rear axle runs `bend` inside the path (bend_target).
  bool leans_into_bends = false;
  double bend = 0.0, bend_rate = 0.0;
  const Path& path() const { return segs[seg].path; }
  double lateral(double t) const { return lc_from * (1.0 - smoothstep5((t - lc_t0) / lc_dur)) + nudge; }
  double lateral_rate(double t) const { return -lc_from * smoothstep5_rate((t - lc_t0) / lc_dur) / lc_dur + nudge_rate; }
};

// Speed cap every 2 m along a path: the lane's or connector's limit and lat_max of
// lateral acceleration in its curvature.
std::vector<double> speed_caps(const scene::Map& map, const Path& p, const Cornering& how) {
  std::vector<double> vmax;
  const double wb = scene::kPacifica.wheel_base;
  for (double s = 0.0; s <= p.length() + 2.0; s += 2.0) {
    double lim = 40.0;
    const double at = std::min(s, p.length());
    const MapId e = p.element_at(at);
    if (const auto* lane = map.lane(e); lane && lane->speed_limit) lim = *lane->speed_limit;
    if (const auto* c = map.lane_connector(e); c && c->speed_limit) lim = std::min(lim, *c->speed_limit);
    // The curvature the driver steers: the heading's turn over 1.5 m (the path's own
    // curvature is smoothed over 4 m, which halves a tight turn's peak).
    auto turn_rate = [&](double u) {
      const double a = std::clamp(u - 0.75, 0.0, p.length()), b = std::clamp(u + 0.75, 0.0, p.length());
      return b > a ? scene::wrap_angle(p.heading(b) - p.heading(a)) / (b - a) : 0.0;
    };
    const double k = std::max(std::abs(p.curvature(at)), std::abs(turn_rate(at)));
    lim = std::min(lim, std::sqrt(how.lat_max / std::max(k, 1e-4)));
    // The steering angle atan(wb k) changes at wb k' v / (1 + (wb k)^2) rad/s.
    if (std::isfinite(how.steer_rate_max)) {
      const double dk = std::abs(turn_rate(at + 1.0) - turn_rate(at - 1.0)) / 2.0;
      if (dk > 1e-6) lim = std::min(lim, std::max(how.steer_rate_max * (1.0 + wb * wb * k * k) / (wb * dk), 1.0));
    }
    vmax.push_back(lim);
  }
  return vmax;
}

// The expert leans into bends, as a driver keeps the car's body (not its rear axle) in the
// lane. A rear axle on a path of curvature k has the front bumper (f ahead) k f^2 / 2
// outside the path and its own sides on it, so the body is centred when the rear axle runs
// k f^2 / 4 inside. The target reads the curvature where the front will be in a moment
// (2 m plus the filter's lag ahead), capped smoothly to keep 0.1 m of lane beside the
// body, and the offset follows it critically damped (kBendOmega): a smooth heading.
// Measured on the tuning suites (seeds 55 and 56): log replay's CLS-NR +0.4 to +0.9.
constexpr double kBendLead = 2.0, kBendOmega = 3.0;
double bend_target(const Driver& d, double lane_width) {
  const double cap = std::max(0.0, 0.5 * (lane_width - d.width) - 0.1);
  if (cap <= 0.0) return 0.0;
  const Path& p = d.path();
  const double lead = kBendLead + 2.0 / kBendOmega * d.v;
  const double raw = p.curvature(std::min(d.s + lead, p.length())) * d.front * d.front * 0.25;
  return cap * std::tanh(raw / cap);
}

// The highest speed at arc s, at most v, from which every cap within `horizon` ahead
// is met braking at `decel`.
double reachable_speed(const std::vector<double>& vmax, double path_length, double s, double v, double horizon, double decel) {
  const double cap = v;
  for (double ahead = 0.0; ahead <= horizon && s + ahead < path_length; ahead += 2.0) {
    const double lim = std::min(cap, vmax[std::min(vmax.size() - 1, static_cast<size_t>((s + ahead) / 2.0))]);
    v = std::min(v, std::sqrt(lim * lim + 2.0 * decel * ahead));
  }
  return v;
}

Segment make_segment(const scene::Map& map, std::vector<MapId> elements, const Cornering& how) {
  Segment g;
  g.path = Path(map, std::move(elements));
  const Path& p = g.path;
  for (size_t k = 0; k < p.elements().size(); ++k)
    if (const auto* c = map.lane_connector(p.elements()[k])) {
      const double a0 = p.element_start(k), a1 = k + 1 < p.elements().size() ? p.element_start(k + 1) : p.length();
      g.connectors.push_back({a0, a1, c->id, c->has_traffic_light()});
    }
  // Crosswalks and stop signs met along the path (sampled every 0.75 m).
  std::unordered_map<MapId, size_t> crosswalk_index;
  std::set<MapId> seen_sl;
  for (double s = 0.0; s < p.length(); s += 0.75) {
    const Point q = p.pose(s).point();
    for (const auto& ref : map.objects_at(q, scene::Layer::Crosswalk)) {
      const auto [it, first] = crosswalk_index.try_emplace(map.id_of(ref), g.crosswalks.size());
      if (first) g.crosswalks.push_back({s, s, &map.polygon_of(ref)});
      g.crosswalks[it->second].a1 = s;
    }
    for (const auto& ref : map.objects_at(q, scene::Layer::StopLine)) {
      const MapId id = map.id_of(ref);
      const scene::StopLine* sl = map.stop_line(id);
      if (!sl || sl->type != scene::StopLineType::StopSign || !seen_sl.insert(id).second) continue;
      Segment::StopSign st;
      st.arc = s;
      for (const auto& c : g.connectors)
        if (c.a0 >= s) {
          st.connector = c.id;
          break;
        }
      if (st.connector) g.stop_signs.push_back(st);
    }
  }
  g.vmax = speed_caps(map, p, how);
  for (double s = 0.0; s <= p.length() + 2.0; s += 2.0) {
    const double h = p.heading(std::min(s, p.length()));
    g.heading.push_back(g.heading.empty() ? h : g.heading.back() + scene::wrap_angle(h - g.heading.back()));
  }
  return g;
}

// Splits a route at lane changes: a lane followed by a lane of the same roadblock.
std::vector<std::vector<MapId>> split_route(const scene::Map& map, const std::vector<MapId>& route) {
  std::vector<std::vector<MapId>> out(1);
  for (size_t k = 0; k < route.size(); ++k) {
    if (k > 0) {
      const auto* a = map.lane(route[k - 1]);
      const auto* b = map.lane(route[k]);
      if (a && b && a->roadblock_id == b->roadblock_id) out.emplace_back();
    }
    out.back().push_back(route[k]);
  }
  return out;
}

}  // namespace

double safe_start_speed(const scene::Map& map, const std::vector<MapId>& route, double s0, double v, bool is_ego) {
  const Path path(map, split_route(map, route).front());
  return reachable_speed(speed_caps(map, path, cornering_of(is_ego)), path.length(), s0, v, 120.0, 0.8);
}

namespace {

// The connector a driver is in or next enters (within 50 m): id, distance and time to it.
struct Approach {
  MapId id = 0;
  double dist = INFINITY, eta = INFINITY;
  bool inside = false;
};

// What one driver's rules ask of it this step: the IDM acceleration so far, its desired
// speed, and the distances from its front bumper to where it must stop.
struct Command {
  double a = 0.0, v0 = 0.0;
  std::vector<double> stops;
  bool traced = false;           // HOPLAN_TRACE_AGENTS lists this driver: keep `why`
  std::vector<const char*> why;  // the rule behind each stop, when traced (no allocation otherwise)
  void stop(double gap, const char* rule) {
    stops.push_back(gap);
    if (traced) why.push_back(rule);
  }
};

// The world stepped at 20 Hz: each step places everyone, records the frame, lets every
// driver decide (the methods below, in the order they are applied) and integrates.
class Stepper {
 public:
  Stepper(const Town& town, const scene::Map& map, const WorldSpec& spec);
  SimulatedWorld run(const GiveUp& give_up);

 private:
  void locate(double t);
  void record(int k, double t);
  void count_contacts();
  std::string describe(size_t i) const;
  double command(size_t i, double t);
  void try_lane_change(size_t i, double t);
  // my_lat: the driver's lateral offset from its path as the step began (before a lane change).
  template <class F>
  void for_each_leader(size_t i, double my_lat, F&& f) const;
  void follow_vehicles(size_t i, double my_lat, Command& c) const;
  std::optional<double> crossing_gap(size_t i, size_t j, double my_lat) const;
  void watch_crossing(size_t i, double my_lat, Command& c) const;
  void settle_start_speeds();
  void settle_junctions();
  double pass_statics(size_t i, double my_lat, Command& c);
  void steer_nudge(size_t i, double target, Command& c);
  bool watch_pedestrians(size_t i, double my_lat, Command& c) const;
  void obey_lights(size_t i, double t, Command& c);
  void stop_signs(size_t i, double t, Command& c);
  bool stop_sign_clear(size_t i, const Segment::StopSign& ss, const ConnectorInfo* ci, bool all_way) const;
  // may_commit: a driver too close to stop goes on (false at the start: nobody has committed yet).
  bool give_way(size_t i, double t, Command& c, bool may_commit = true) const;
  double resolve(size_t i, const Command& c) const;
  void integrate(double t);
  void walk_pedestrians();
  // Where pedestrian p is `ahead` s from now on its script (its own clock, see walk_pedestrians).
  Point pedestrian(size_t p, double ahead) const { return pedestrian_at(spec_.pedestrians[p], ped_clock_[p] + ahead); }
  bool yields_to(MapId mine, MapId other) const {
    const ConnectorInfo* a = town_.connector(mine);
    const ConnectorInfo* b = town_.connector(other);
    if (!a || !b) return false;
    return b->rank > a->rank || (b->rank == a->rank && other < mine);
  }

  const Town& town_;
  const scene::Map& map_;
  const WorldSpec& spec_;
  std::vector<Driver> drivers_;
  std::vector<std::pair<MapId, Point>> signalised_;  // connector, where it begins
  std::vector<std::array<Point, 4>> static_box_;
  std::vector<double> accel_;
  std::vector<Pose> pose_;
  std::vector<Point> facing_;  // (cos, sin) of each pose's heading, for the pairwise culls
  // p in driver i's frame, from the cached (cos, sin).
  Point local(size_t i, Point p) const { return scene::to_local(pose_[i], facing_[i], p); }
  std::vector<Point> centre_;
  std::vector<std::array<Point, 4>> box_;
  std::vector<Approach> approach_;
  std::vector<double> ped_clock_;
  std::vector<Point> ped_now_;  // each pedestrian's position this step (placed by locate)
  size_t ego_ = 0;
  std::unordered_map<MapId, std::vector<int>> on_connector_;
  SimulatedWorld out_;
  double cur_t_ = 0.0;  // the step's time, for the debug lines
  // Debugging the world (docs/scenario-world.md): every agent-agent contact, and each step
  // of the drivers whose tokens are listed ("ego" for the expert).
  bool debug_contacts_ = std::getenv("HOPLAN_DEBUG_CONTACTS") != nullptr;
  std::string trace_ = std::getenv("HOPLAN_TRACE_AGENTS") ? std::getenv("HOPLAN_TRACE_AGENTS") : "";
};

Stepper::Stepper(const Town& town, const scene::Map& map, const WorldSpec& spec) : town_(town), map_(map), spec_(spec) {
  drivers_.reserve(spec.vehicles.size());
  int ego = -1;
  for (const VehicleSpec& v : spec.vehicles) {
    Driver d;
    d.spec = &v;
    try {
      for (auto& elements : split_route(map, v.route)) d.segs.push_back(make_segment(map, std::move(elements), cornering_of(v.is_ego)));
    } catch (const std::exception& e) {
      throw std::invalid_argument("vehicle " + v.token + ": " + e.what());
    }
    d.s = v.s0, d.v = v.v0;
    if (v.is_ego) {
      if (ego >= 0) throw std::invalid_argument("world: more than one ego vehicle");
      ego = static_cast<int>(drivers_.size());
      d.front = scene::kPacifica.front_length;
      d.center = scene::kPacifica.center_offset();
      d.length = scene::kPacifica.length(), d.width = scene::kPacifica.width;
      d.leans_into_bends = true;
      d.bend = bend_target(d, town.lane_width);
    } else {
      d.front = 0.5 * v.length;
      d.length = v.length, d.width = v.width;
    }
    d.static_extent.assign(spec.statics.size(), std::nullopt);
    drivers_.push_back(std::move(d));
  }
  if (ego < 0) throw std::invalid_argument("world: no ego vehicle");
  ego_ = static_cast<size_t>(ego);
  for (const auto& c : map.data().lane_connectors)
    if (c.has_traffic_light()) signalised_.push_back({c.id, c.baseline.front()});
  for (const StaticSpec& s : spec.statics) static_box_.push_back(scene::box_corners(s.pose, s.length, s.width));
  ped_clock_.assign(spec.pedestrians.size(), 0.0);
  ped_now_.resize(spec.pedestrians.size());
  const size_t n = drivers_.size();
  accel_.resize(n), pose_.resize(n), facing_.resize(n), centre_.resize(n), box_.resize(n), approach_.resize(n);
}

SimulatedWorld Stepper::run(const GiveUp& give_up) {
  const int steps = static_cast<int>(std::lround(spec_.duration_s / kLogDt));
  const int per_second = static_cast<int>(std::lround(1.0 / kLogDt));
  out_.frames.reserve(static_cast<size_t>(steps));
  for (int k = 0; k < steps; ++k) {
    if (give_up && k > 0 && k % per_second == 0 && give_up(out_.frames)) break;
    const double t = k * kLogDt;
    cur_t_ = t;
    locate(t);
    if (k == 0) {
      settle_junctions();
      locate(t);
      settle_start_speeds();
    }
    record(k, t);
    count_contacts();
    for (size_t i = 0; i < drivers_.size(); ++i)
      if (!drivers_[i].gone) accel_[i] = command(i, t);
    integrate(t);
    walk_pedestrians();
  }
  return std::move(out_);
}

// Poses and boxes at time t, where each pedestrian stands, and the connector each driver
// is in or comes up to.
void Stepper::locate(double t) {
  for (size_t p = 0; p < ped_now_.size(); ++p) ped_now_[p] = pedestrian(p, 0.0);
  on_connector_.clear();
  for (size_t i = 0; i < drivers_.size(); ++i) {
    Driver& d = drivers_[i];
    if (d.gone) continue;
    pose_[i] = d.path().pose(d.s, d.lateral(t) + d.bend);
    pose_[i].heading = scene::wrap_angle(pose_[i].heading + std::atan2(d.lateral_rate(t) + d.bend_rate, std::max(d.v, 0.5)));
    facing_[i] = {std::cos(pose_[i].heading), std::sin(pose_[i].heading)};
    centre_[i] = scene::to_global(pose_[i], {d.center, 0.0});
    box_[i] = scene::box_corners({centre_[i].x, centre_[i].y, pose_[i].heading}, d.length, d.width);
    approach_[i] = {};
    const double fs = d.s + d.front;
    for (const auto& c : d.segs[d.seg].connectors) {
      if (c.a1 < d.s - d.front) continue;  // left behind (rear clear of it)
      if (c.a0 - fs > 90.0) break;  // far enough to see priority traffic 7 s out at 12 m/s
      // The time to it, at the acceleration it has now (a driver speeding up gets there
      // sooner than its speed says; one crawling in a queue does not count as coming).
      const double dist = std::max(0.0, c.a0 - fs), gain = d.v >= 2.0 ? std::clamp(d.a, 0.0, 1.0) : 0.0;
      const double eta = gain > 0.05 ? (std::sqrt(d.v * d.v + 2.0 * gain * dist) - d.v) / gain : dist / std::max(d.v, 1.0);
      approach_[i] = {c.id, dist, std::min(eta, dist / std::max(d.v, 1.0)), c.a0 <= fs};
      on_connector_[c.id].push_back(static_cast<int>(i));
      break;
    }
  }
}

void Stepper::record(int k, double t) {
  scene::Frame f;
  f.timestamp_us = static_cast<std::int64_t>(k) * 50'000;
  const Point eye = pose_[ego_].point();
  auto seen = [&](Point q) { return near(q, eye, kSensorRange); };
  for (size_t i = 0; i < drivers_.size(); ++i) {
    const Driver& d = drivers_[i];
    if (d.gone || (i != ego_ && !seen(centre_[i]))) continue;
    const double kap = d.path().curvature(d.s);
    if (d.spec->is_ego) {
      scene::EgoState& e = f.ego;
      e.timestamp_us = f.timestamp_us;
      e.rear_axle = pose_[i];
      e.vx = d.v, e.vy = 0.0;
      e.ax = d.a, e.ay = d.v * d.v * kap;
      e.yaw_rate = d.v * kap;
      continue;
    }
    scene::TrackedObject o;
    o.track_token = d.spec->token;
    o.type = d.spec->type;
    o.center = {centre_[i].x, centre_[i].y, pose_[i].heading};
    o.length = d.length, o.width = d.width, o.height = d.spec->height;
    o.vx = d.v * std::cos(pose_[i].heading), o.vy = d.v * std::sin(pose_[i].heading);
    f.objects.push_back(std::move(o));
  }
  for (size_t pi = 0; pi < spec_.pedestrians.size(); ++pi) {
    const PedestrianSpec& p = spec_.pedestrians[pi];
    const Point q = ped_now_[pi], q1 = pedestrian(pi, 0.1);
    if (!seen(q)) continue;
    const Point vel = 10.0 * (q1 - q);
    scene::TrackedObject o;
    o.track_token = p.token;
    o.type = scene::ObjectType::Pedestrian;
    const double h = scene::norm(vel) > 0.05 ? std::atan2(vel.y, vel.x) : 0.0;
    o.center = {q.x, q.y, h};
    o.length = 0.7, o.width = 0.7, o.height = 1.75;
    o.vx = vel.x, o.vy = vel.y;
    f.objects.push_back(std::move(o));
  }
  for (const StaticSpec& s : spec_.statics) {
    if (!seen(s.pose.point())) continue;
    scene::TrackedObject o;
    o.track_token = s.token;
    o.type = s.type;
    o.center = s.pose;
    o.length = s.length, o.width = s.width, o.height = s.height;
    f.objects.push_back(std::move(o));
  }
  for (const auto& [c, at] : signalised_)
    if (seen(at)) f.lights.push_back({c, light_at(spec_, c, t)});
  out_.frames.push_back(std::move(f));
}

void Stepper::count_contacts() {
  const size_t n = drivers_.size();
  for (size_t i = 0; i < n; ++i)
    for (size_t j = i + 1; j < n; ++j)
      if (!drivers_[i].gone && !drivers_[j].gone && !drivers_[i].spec->is_ego && !drivers_[j].spec->is_ego &&
          near(centre_[i], centre_[j], 0.5 * (drivers_[i].length + drivers_[j].length)) && scene::boxes_overlap(box_[i], box_[j])) {
        ++out_.agent_contacts;
        if (debug_contacts_)
          std::fprintf(stderr, "contact t %.2f heading difference %.2f\n  %s\n  %s\n", cur_t_, scene::wrap_angle(pose_[i].heading - pose_[j].heading),
                       describe(i).c_str(), describe(j).c_str());
      }
}

// One driver's state in a line, for HOPLAN_DEBUG_CONTACTS and HOPLAN_TRACE_AGENTS.
std::string Stepper::describe(size_t i) const {
  const Driver& d = drivers_[i];
  const MapId e = d.path().element_at(std::min(d.s, d.path().length()));
  std::string where = "lane " + std::to_string(e);
  if (const ConnectorInfo* ci = town_.connector(e)) {
    const auto* lc = map_.lane_connector(e);
    const int light = lc && lc->has_traffic_light() ? static_cast<int>(light_at(spec_, e, cur_t_)) : -1;
    where = "connector " + std::to_string(e) + " junction " + std::to_string(ci->junction) + " control " +
            std::to_string(static_cast<int>(town_.junctions[static_cast<size_t>(ci->junction)].control)) + " turn " +
            std::to_string(static_cast<int>(ci->turn)) + " rank " + std::to_string(ci->rank) + " light " + std::to_string(light);
  }
  char b[240];
  std::snprintf(b, sizeof b, "%s type %d length %.1f v %.2f (wants %.1f) a %.2f at (%.1f, %.1f) heading %.2f nudge %.2f lane change %s, ", d.spec->token.c_str(),
                static_cast<int>(d.spec->type), d.length, d.v, d.spec->desired_speed, d.a, pose_[i].x, pose_[i].y, pose_[i].heading, d.nudge,
                cur_t_ - d.lc_t0 < d.lc_dur ? "under way" : "none");
  return b + where;
}

double Stepper::command(size_t i, double t) {
  Driver& d = drivers_[i];
  const double my_lat = d.lateral(t);
  try_lane_change(i, t);
  const VehicleSpec& vs = *d.spec;
  const Segment& sg = d.segs[d.seg];
  const double fs = d.s + d.front;
  Command c;
  c.traced = !trace_.empty() && (trace_.find(vs.token) != std::string::npos || (vs.is_ego && trace_ == "ego"));
  // Desired speed: cruise, the limits and curvature ahead (braking 1 m/s^2 to them).
  c.v0 = std::max(reachable_speed(sg.vmax, sg.path.length(), d.s, vs.desired_speed, 80.0, 1.0), 0.1);
  c.a = std::max(vs.style.accel * (1.0 - std::pow(d.v / c.v0, 4)), -2.0);
  follow_vehicles(i, my_lat, c);
  watch_crossing(i, my_lat, c);
  steer_nudge(i, pass_statics(i, my_lat, c), c);
  const bool ped_stop = watch_pedestrians(i, my_lat, c);
  obey_lights(i, t, c);
  if (vs.stop_at && d.seg == 0 && (!vs.stop_until_t || t < *vs.stop_until_t)) c.stop(*vs.stop_at - fs, "scripted stop");
  stop_signs(i, t, c);
  const bool yielding = give_way(i, t, c);
  if (vs.is_ego) {
    SimulatedWorld::Decisions& dec = out_.expert;
    if (yielding && !d.was_yielding) ++dec.yields;
    if (ped_stop && d.v < 0.3 && !d.was_ped_stopped) ++dec.pedestrian_stops;
    d.was_ped_stopped = ped_stop && d.v < 0.3;
  }
  d.was_yielding = yielding;
  // A lane change not yet made: do not run out of lane.
  if (d.seg + 1 < d.segs.size()) c.stop(sg.path.length() - fs - 3.0, "lane change not made");
  // The expert's route ends at the town's edge: it pulls up there rather than drive off the map.
  else if (vs.is_ego) c.stop(sg.path.length() - fs - 2.0, "route end");
  if (c.traced) {
    const auto k = std::min_element(c.stops.begin(), c.stops.end());
    const double nearest = k == c.stops.end() ? INFINITY : *k;
    const char* rule = k == c.stops.end() ? "-" : c.why[static_cast<size_t>(k - c.stops.begin())];
    std::string lead = "none";
    double lead_gap = INFINITY;
    for_each_leader(i, my_lat, [&](size_t j, double gap) {
      if (gap < lead_gap) lead_gap = gap, lead = drivers_[j].spec->token;
    });
    std::fprintf(stderr, "t %.2f %s; free-road/IDM a %.2f, nearest stop %.2f m (%s), yielding %d, leader %s %.1f m\n", t, describe(i).c_str(), c.a, nearest, rule,
                 static_cast<int>(yielding), lead.c_str(), lead_gap);
  }
  return resolve(i, c);
}

// Lane change: to the next segment when the target lane has room ahead and behind.
void Stepper::try_lane_change(size_t i, double t) {
  Driver& d = drivers_[i];
  const VehicleSpec& vs = *d.spec;
  const Path& path = d.segs[d.seg].path;
  const double front_s = d.s + d.front;
  // Moving (a car standing at the lane's end would slide sideways), and not in the last 6 m.
  if (!(d.seg + 1 < d.segs.size() && t >= vs.lane_change_after && d.v > 1.0 && d.s >= path.element_start(path.elements().size() - 1) + 2.0 &&
        path.length() - front_s > 6.0))
    return;
  // A pass is made once what it passes is near: a vehicle ahead in the lane, or a static
  // object in it, within 25 m + 2.5 s at the current speed, or the lane's end that near.
  bool behind_vehicle = false;
  if (vs.lane_change_passes && d.seg == 0) {
    const double reach = 25.0 + 2.5 * d.v;
    bool near = path.length() - front_s < reach;
    for_each_leader(i, d.lateral(t), [&](size_t j, double gap) {
      if (gap < reach) near = true, behind_vehicle |= drivers_[j].v > 0.5;
    });
    for (const auto& e : d.static_extent)
      if (e && e->arc0 > front_s - 1.0 && e->arc0 - front_s < reach && e->lo < 0.5 * town_.lane_width && e->hi > -0.5 * town_.lane_width) near = true;
    if (!near) return;
  }
  const Path& next = d.segs[d.seg + 1].path;
  const auto me = next.project_near(pose_[i].point(), 0.0, 0.0, next.length());
  bool room = me.distance < 6.0;
  for (size_t j = 0; j < drivers_.size() && room; ++j) {
    const Driver& o = drivers_[j];
    if (j == i || o.gone || scene::distance(centre_[j], centre_[i]) > 80.0) continue;
    const auto pr = next.project_near(centre_[j], me.arc, 80.0, 80.0, 4.0);
    if (std::abs(pr.lateral) > 0.5 * (town_.lane_width + o.width) || pr.distance > 4.0) continue;
    if (pr.arc >= me.arc) room = pr.arc - 0.5 * o.length - (me.arc + d.front) >= 3.0 + 0.8 * d.v + 2.0 * std::max(0.0, d.v - o.v);
    else room = (me.arc - (d.length - d.front)) - (pr.arc + 0.5 * o.length) >= 3.0 + 0.9 * o.v + 2.5 * std::max(0.0, o.v - d.v);
  }
  for (size_t j = 0; j < spec_.statics.size() && room; ++j) {
    const auto pr = next.project_near(spec_.statics[j].pose.point(), me.arc, 10.0, 60.0);
    if (std::abs(pr.lateral) < 0.5 * (town_.lane_width + spec_.statics[j].width) && pr.arc > me.arc - 8.0 && pr.arc < me.arc + 25.0) room = false;
  }
  if (room) {
    d.seg += 1;
    std::fill(d.static_extent.begin(), d.static_extent.end(), std::nullopt);
    d.s = me.arc;
    d.lc_from = me.lateral - d.nudge;
    d.lc_t0 = t;
    d.lc_dur = std::clamp(30.0 / std::max(d.v, 1.0), 3.5, 6.0);
    if (vs.is_ego) {
      const bool pass = vs.lane_change_passes && d.seg == 1;  // the route's first change
      ++out_.expert.lane_changes;
      out_.expert.passes += pass;
      out_.expert.overtakes += pass && behind_vehicle;
    }
  } else if (vs.is_ego) {
    ++out_.expert.lane_change_waits;
  }
}

// Each vehicle ahead of driver i in its corridor, moving the same way: f(j, gap), the gap
// bumper to bumper along the path.
template <class F>
void Stepper::for_each_leader(size_t i, double my_lat, F&& f) const {
  const Driver& d = drivers_[i];
  const Path& p = d.path();
  const double fs = d.s + d.front;
  // A leader's heading is within 1 rad of the path's where it stands: whoever points
  // farther from the path here than the path turns ahead (plus 1 rad, plus the 2 m
  // sampling and this step's steering offset) cannot be one.
  const double here = p.heading(d.s);
  const double max_dev = d.segs[d.seg].turn_within(d.s, 160.0) + 1.0 + 0.7;
  for (size_t j = 0; j < drivers_.size(); ++j) {
    if (j == i || drivers_[j].gone) continue;
    if (std::abs(centre_[j].x - centre_[i].x) > 90.0 || std::abs(centre_[j].y - centre_[i].y) > 90.0) continue;
    if (max_dev < std::numbers::pi && std::abs(scene::wrap_angle(pose_[j].heading - here)) > max_dev) continue;
    const Point rel = local(i, centre_[j]);
    if (rel.x < -2.0 || rel.x > 90.0 || std::abs(rel.y) > 0.5 * rel.x + 8.0) continue;
    const double dist = scene::norm(rel);  // the arc to it is at least this
    const auto pr = p.project_near(centre_[j], d.s + dist, 8.0, 0.6 * dist + 8.0, 10.0);
    if (pr.arc <= d.s || pr.distance > 10.0) continue;
    const double half = 0.5 * (d.width + drivers_[j].width) + 0.3;
    const double rel_heading = scene::wrap_angle(pose_[j].heading - p.heading(pr.arc));
    if (std::abs(rel_heading) > 1.0) continue;
    // One coming over into the corridor (a nudge, a lane change) counts where it will be in 1.5 s.
    const double lat_soon = pr.lateral + 1.5 * drivers_[j].v * std::sin(rel_heading);
    const bool in_corridor = [&](double lat) { return std::abs(lat - my_lat) < half || std::abs(lat) < half; }(pr.lateral);
    const bool coming = std::abs(lat_soon) < std::abs(pr.lateral) && (std::abs(lat_soon - my_lat) < half || std::abs(lat_soon) < half);
    if (!in_corridor && !coming) continue;
    f(j, pr.arc - fs - 0.5 * drivers_[j].length);
  }
}

// IDM behind the moving leaders, a stop behind the standing ones.
void Stepper::follow_vehicles(size_t i, double my_lat, Command& c) const {
  const Driver& d = drivers_[i];
  const DrivingStyle& st = d.spec->style;
  for_each_leader(i, my_lat, [&](size_t j, double gap) {
    const double v_lead = drivers_[j].v;
    if (v_lead < 0.5) {
      c.stop(gap - st.min_gap, "standing leader");
      return;
    }
    const double s_star = st.min_gap + std::max(0.0, d.v * st.headway + d.v * (d.v - v_lead) / (2.0 * std::sqrt(st.accel * st.decel)));
    c.a = std::min(c.a, st.accel * (1.0 - std::pow(d.v / c.v0, 4) - std::pow(s_star / std::max(gap, 0.1), 2)));
  });
}

// Agents are placed lane by lane, blind to the junctions they start in or near: at t = 0
// nobody may be where the rules would not have let it be. Gone: whoever starts inside a
// junction against a light that is not green, or inside a connector crossing one that a
// driver placed before it (the ego first) already occupies. Slowed to stop in time
// (braking 2.5 m/s^2): whoever comes up to a light that is not green, a stop sign, or a
// junction where it must give way. Followers are then settled behind them.
void Stepper::settle_junctions() {
  constexpr double kBrake = 2.5;
  std::vector<size_t> order{ego_};
  for (size_t i = 0; i < drivers_.size(); ++i)
    if (i != ego_) order.push_back(i);
  std::vector<size_t> inside;  // kept drivers inside a connector, in placement order
  for (size_t i : order) {
    Driver& d = drivers_[i];
    const Approach& me = approach_[i];
    if (d.gone || !me.id || !me.inside) continue;
    const auto* lc = map_.lane_connector(me.id);
    bool drop = lc && lc->has_traffic_light() && light_at(spec_, me.id, 0.0) != scene::LightStatus::Green;
    if (const ConnectorInfo* ci = town_.connector(me.id))
      for (size_t j : inside)
        drop |= std::find(ci->conflicts.begin(), ci->conflicts.end(), approach_[j].id) != ci->conflicts.end();
    if (drop && i != ego_) d.gone = true;
    else inside.push_back(i);
  }
  // give_way reads who is where: rebuild it without the dropped.
  locate(0.0);
  for (size_t i = 0; i < drivers_.size(); ++i) {
    Driver& d = drivers_[i];
    const Approach& me = approach_[i];
    if (d.gone || i == ego_ || !me.id || me.inside) continue;
    double stop = INFINITY;  // from the front bumper
    const auto* lc = map_.lane_connector(me.id);
    if (lc && lc->has_traffic_light() && d.spec->obeys_lights && light_at(spec_, me.id, 0.0) != scene::LightStatus::Green) {
      if (me.dist < 4.0) {  // past its stop line on red: it would run it
        d.gone = true;
        continue;
      }
      stop = me.dist - 4.5;
    }
    for (const auto& ss : d.segs[d.seg].stop_signs)
      if (ss.connector == me.id) stop = std::min(stop, ss.arc - (d.s + d.front));
    Command c;
    if (give_way(i, 0.0, c, /*may_commit=*/false)) stop = std::min(stop, me.dist - 1.0);
    if (std::isfinite(stop)) d.v = std::min(d.v, std::sqrt(2.0 * kBrake * std::max(0.0, stop - 0.3)));
  }
}

// How far ahead of driver i's front bumper vehicle j's box stands across i's corridor,
// when j is not heading i's way and will not have cleared the corridor by the time i
// gets there.
std::optional<double> Stepper::crossing_gap(size_t i, size_t j, double my_lat) const {
  const Driver& d = drivers_[i];
  const Driver& o = drivers_[j];
  const Point gap_xy = centre_[j] - pose_[i].point();
  if (std::abs(gap_xy.x) > 40.0 || std::abs(gap_xy.y) > 40.0) return std::nullopt;
  // Its centre in i's frame, and the heading difference, from the cached (cos, sin).
  const Point rel = local(i, centre_[j]);
  const double reach = 0.5 * o.length + d.front;
  if (rel.x < -reach || rel.x > 25.0 + reach || std::abs(rel.y) > 0.5 * rel.x + reach + 3.0) return std::nullopt;
  if (scene::dot(facing_[i], facing_[j]) > std::cos(0.5)) return std::nullopt;  // within 0.5 rad: a leader (for_each_leader) or alongside
  const double half = 0.5 * d.width + 0.3, fs = d.s + d.front;
  // Wholly to one side of the corridor, however much the path bends within 45 m: not across it.
  const double bend = std::sin(std::min(d.segs[d.seg].turn_within(d.s, 45.0), 1.5));
  int left = 0, right = 0;
  for (const Point& q : box_[j]) {
    const auto [x, y] = local(i, q);
    const double bound = half + std::abs(my_lat) + 1.5 + std::max(x, 0.0) * bend;
    left += y > bound, right += y < -bound;
  }
  if (left == 4 || right == 4) return std::nullopt;
  const Extent e = extent_on(d.path(), box_[j], d.s + std::max(rel.x, 0.0));
  if (e.dist > 4.0 || e.hi < my_lat - half || e.lo > my_lat + half || e.arc1 < fs || e.arc0 > fs + 25.0) return std::nullopt;
  // Moving across: cleared before i arrives (with 0.8 s to spare) is no reason to stop.
  const double gap = std::max(0.0, e.arc0 - fs);
  const double v_lat = o.v * std::sin(scene::wrap_angle(pose_[j].heading - d.path().heading(std::clamp(e.arc0, 0.0, d.path().length()))));
  const double to_clear = v_lat > 0.2 ? (my_lat + half - e.lo) / v_lat : v_lat < -0.2 ? (e.hi - (my_lat - half)) / -v_lat : INFINITY;
  if (to_clear + 0.8 < gap / std::max(d.v, 0.5)) return std::nullopt;
  return gap;
}

// Vehicles standing across the corridor ahead (a junction's crossing traffic, a turn
// swinging wide): stop short of them. Two that stand in each other's way: the nearer
// one to the other goes on (the other stops), ties to the lower index.
void Stepper::watch_crossing(size_t i, double my_lat, Command& c) const {
  const Point me = pose_[i].point();
  for (size_t j = 0; j < drivers_.size(); ++j) {
    // The cheapest cull first, inline: nobody 40 m away on either axis stands across the next 25 m.
    if (std::abs(centre_[j].x - me.x) > 40.0 || std::abs(centre_[j].y - me.y) > 40.0) continue;
    if (j == i || drivers_[j].gone) continue;
    const auto gap = crossing_gap(i, j, my_lat);
    if (!gap) continue;
    const double their_lat = drivers_[j].lateral(cur_t_);
    if (const auto theirs = crossing_gap(j, i, their_lat); theirs && (*gap < *theirs || (*gap == *theirs && i < j))) continue;
    c.stop(*gap - 1.0, "vehicle across the path");
  }
}

// Start speeds planned one vehicle at a time may not fit together: nobody starts faster
// than it can stop behind its leader (braking 2 m/s^2 after 0.4 s, the expert 1.5), leaders first.
void Stepper::settle_start_speeds() {
  // Until nothing changes: a queue listed back to front needs a pass per car.
  bool changed = true;
  for (size_t pass = 0; changed && pass <= drivers_.size(); ++pass) {
    changed = false;
    for (size_t i = 0; i < drivers_.size(); ++i) {
      Driver& d = drivers_[i];
      if (d.gone) continue;
      const double b = d.spec->is_ego ? 1.5 : 2.0;
      for_each_leader(i, 0.0, [&](size_t j, double gap) {
        // 0.4 s of its own speed kept for the jerk-limited onset of its braking.
        const double room = std::max(0.0, gap - d.spec->style.min_gap - 0.4 * d.v);
        const double v = std::sqrt(drivers_[j].v * drivers_[j].v + 2.0 * b * room);
        if (v < d.v - 1e-9) d.v = v, changed = true;
      });
    }
  }
}

// Static objects: steer around those that stick into the lane where there is room (on the
// road, nobody coming the other way), stop behind the rest. Returns the nudge wanted.
double Stepper::pass_statics(size_t i, double my_lat, Command& c) {
  Driver& d = drivers_[i];
  const Path& p = d.path();
  const double fs = d.s + d.front;
  double nudge_target = 0.0;
  // Obstacles beyond the next junction are passed after it: nobody crosses a junction leaning out.
  double junction_ahead = INFINITY;
  for (const auto& conn : d.segs[d.seg].connectors)
    if (conn.a0 > fs) {
      junction_ahead = conn.a0;
      break;
    }
  for (size_t j = 0; j < spec_.statics.size(); ++j) {
    const StaticSpec& sto = spec_.statics[j];
    if (std::abs(sto.pose.x - centre_[i].x) > 60.0 || std::abs(sto.pose.y - centre_[i].y) > 60.0) continue;
    const Point rel = local(i, sto.pose.point());
    if (rel.x < -d.length - 3.0 || rel.x > 55.0 || std::abs(rel.y) > 0.3 * std::max(rel.x, 0.0) + 0.5 * sto.length + 4.5) continue;
    if (!d.static_extent[j]) d.static_extent[j] = extent_on(p, static_box_[j], d.s);
    const Extent& e = *d.static_extent[j];
    if (e.arc1 <= d.s - d.length || e.arc0 > d.s + 50.0 || e.arc0 > junction_ahead || e.dist > 6.0) continue;
    // Clearance kept from it: the expert 0.6 m (room for a tracking controller replaying
    // it, and for nuPlan's time-to-collision projection), agents 0.35 m.
    const double half = 0.5 * d.width + (d.spec->is_ego ? kExpertPassClearance : 0.35);
    // Clear of the lane's middle: only the current offset matters.
    if ((e.hi < -half - 0.05 || e.lo > half + 0.05) && (e.hi < my_lat - half || e.lo > my_lat + half)) continue;
    // Pass on the side away from it.
    const bool pass_left = 0.5 * (e.lo + e.hi) < 0.0;
    const double need = pass_left ? e.hi + half : e.lo - half;
    const double room = nudge_room(town_.lane_width, d.width, d.spec->is_ego);
    // Already out far enough beside it: carry on past it (stopping now would leave it
    // stuck alongside for good).
    if (e.arc0 < fs && std::abs(need) <= room && (pass_left ? my_lat >= need - 0.15 : my_lat <= need + 0.15)) {
      if (std::abs(need) > std::abs(nudge_target)) nudge_target = need;
      continue;
    }
    bool ok = std::abs(need) <= room && e.arc0 > d.s - d.length;
    if (ok) {
      const Pose at = p.pose(std::max(e.arc0, d.s), need);
      for (const Point& q : scene::box_corners({at.x, at.y, at.heading}, d.length + 2.0, d.width)) ok &= map_.in_drivable_area(q);
      for (size_t jj = 0; jj < drivers_.size() && ok; ++jj) {
        if (jj == i || drivers_[jj].gone || scene::distance(centre_[jj], at.point()) > 70.0) continue;
        // Looking 40 m back only for those behind (a car coming up in the next lane).
        const bool coming_up = local(i, centre_[jj]).x < -3.0;
        const auto pr = p.project_near(centre_[jj], d.s, coming_up ? 40.0 : 5.0, 90.0);
        const bool oncoming = std::abs(scene::wrap_angle(pose_[jj].heading - p.heading(pr.arc))) > 2.0;
        const double band = std::abs(pr.lateral - need) - 0.5 * (d.width + drivers_[jj].width);
        if (oncoming && band < 0.5 && pr.arc > d.s - 5.0) ok = false;  // not yet past
        // In the lane it would lean into (same direction): alongside, wait until it has
        // passed. An agent leans up to 1.1 m over the line, into the way of a car coming up
        // behind; it also waits while one is about to be alongside (the expert, its centre
        // kept inside its lane, crosses the line by at most ~0.7 m). Those behind see it
        // coming over (for_each_leader).
        if (!oncoming && std::abs(pr.lateral) > 0.5 * town_.lane_width && band < 0.3 && pr.arc < e.arc1 + 6.0) {
          const Driver& o = drivers_[jj];
          const double behind = (d.s - (d.length - d.front)) - (pr.arc + 0.5 * o.length);
          if (pr.arc > d.s - d.length - 8.0 || (!d.spec->is_ego && behind < 3.0 + 0.6 * o.v + std::max(0.0, o.v - d.v))) ok = false;
        }
      }
    }
    if (ok) {
      if (std::abs(need) > std::abs(nudge_target)) nudge_target = need;
      if (std::abs(my_lat - need) > 0.15) c.stop(e.arc0 - fs - 1.0, "static: swinging out");  // not there yet: hold short
    } else if (std::abs(need) <= room) {
      // Wait far enough back to swing out from a standstill once it can go (0.3 m a metre).
      c.stop(e.arc0 - fs - d.spec->style.min_gap - std::abs(need - my_lat) / 0.3, "static: waiting to pass");
    } else {
      c.stop(e.arc0 - fs - d.spec->style.min_gap, "static: cannot pass");
    }
  }
  return nudge_target;
}

// The nudge moves at most 0.8 m/s: 0.15 m a metre travelled at speed, up to 0.3 m a
// metre when slow (a sharper steer), so that a car that waited close behind an obstacle
// can still pull out; at most 0.7 m/s^2 of lateral acceleration, changed at most at
// 1.2 m/s^3 by the expert (its yaw acceleration stays inside nuPlan's bound), 4 by
// agents; the car slows to 7 m/s while out.
void Stepper::steer_nudge(size_t i, double target, Command& c) {
  Driver& d = drivers_[i];
  const double rate_max = std::min(0.8, std::max(0.15 * d.v, std::min(0.3 * d.v, 0.4)));
  const double jerk = d.spec->is_ego ? 1.2 : 4.0;
  const double want_rate = std::clamp(1.5 * (target - d.nudge), -rate_max, rate_max);
  const double want_accel = std::clamp(2.5 * (want_rate - d.nudge_rate), -0.7, 0.7);
  d.nudge_accel = std::clamp(want_accel, d.nudge_accel - jerk * kLogDt, d.nudge_accel + jerk * kLogDt);
  d.nudge_rate += d.nudge_accel * kLogDt;
  const bool nudging = std::abs(target) > 0.05;
  if (d.spec->is_ego && nudging && !d.was_nudging) ++out_.expert.nudges;
  d.was_nudging = nudging;
  if (nudging) c.v0 = std::min(c.v0, 7.0);
}

// Pedestrians in (or, for the expert, about to step into) a crosswalk on the path, or on
// the path itself. Returns whether one holds it.
bool Stepper::watch_pedestrians(size_t i, double my_lat, Command& c) const {
  const Driver& d = drivers_[i];
  const Segment& sg = d.segs[d.seg];
  const double fs = d.s + d.front;
  const double horizon = d.spec->is_ego ? 3.0 : 0.0;
  bool held = false;
  for (size_t pi = 0; pi < spec_.pedestrians.size(); ++pi) {
    const Point q0 = ped_now_[pi];
    if (std::abs(q0.x - centre_[i].x) > 65.0 || std::abs(q0.y - centre_[i].y) > 65.0) continue;
    const Point rel = local(i, q0);
    if (rel.x < -8.0 || rel.x > 65.0 || std::abs(rel.y) > 0.6 * std::max(rel.x, 0.0) + 10.0) continue;
    for (double dt = 0.0; dt <= horizon + 1e-9; dt += 0.5) {
      const Point q = pedestrian(pi, dt);
      if (local(i, q).x < -3.0) continue;
      // The arc to its nearest path point is at least the distance less the lateral band.
      const double dist = scene::distance(q, pose_[i].point());
      const double back = 8.0 + std::abs(my_lat), ahead = std::max(0.0, std::min(0.6 * dist + 8.0, 60.0 - dist));
      // Only a pedestrian within the band below stops the car: nothing farther is searched for.
      const auto pr = sg.path.project_near(q, d.s + dist, back, ahead, std::abs(my_lat) + 0.5 * d.width + 1.0);
      // On the path ahead of the front bumper (one beside the car waits for it: walk_pedestrians).
      if (pr.arc > fs - 0.5 && std::abs(pr.lateral - my_lat) < 0.5 * d.width + 1.0) c.stop(pr.arc - fs - 2.5, "pedestrian on the path"), held = true;
      for (const auto& cw : sg.crosswalks) {
        if (cw.a1 < fs || cw.a0 > d.s + 60.0) continue;
        if (fs > cw.a0 + 0.5) continue;  // already in it: clear it
        if (scene::contains(*cw.polygon, q)) c.stop(cw.a0 - fs - 1.0, "pedestrian in a crosswalk"), held = true;
      }
    }
  }
  return held;
}

// Lights: stop 4.5 m before the connector on red, and on yellow when it can stop comfortably.
void Stepper::obey_lights(size_t i, double t, Command& c) {
  Driver& d = drivers_[i];
  if (!d.spec->obeys_lights) return;
  const bool is_ego = d.spec->is_ego;
  const double fs = d.s + d.front;
  for (const auto& conn : d.segs[d.seg].connectors) {
    if (!conn.signalised) continue;
    const double gap = conn.a0 - 4.5 - fs;
    if (gap > 100.0 || conn.a0 < fs) continue;
    const auto status = light_at(spec_, conn.id, t);
    if (gap < -0.5) {
      // Past the line, short of the junction (it waited there on green): a slow car holds on red.
      if (status == scene::LightStatus::Red && d.v < 2.0) c.stop(conn.a0 - fs - 0.3, "red light, past the line");
      continue;
    }
    if (status == scene::LightStatus::Green) continue;
    const double need = d.v * d.v / (2.0 * std::max(gap, 0.1));
    if (status == scene::LightStatus::Yellow) {
      const bool stop = need <= (is_ego ? 2.6 : 2.2);
      if (is_ego && d.v > 1.0 && d.yellow_seen.insert(conn.id).second) ++(stop ? out_.expert.yellow_stops : out_.expert.yellow_goes);
      if (!stop) continue;
    } else if (need > 3.5) {
      continue;  // too late to stop: go
    }
    c.stop(gap, "light");
  }
}

// Stop signs: a full stop at the line, a wait (1 s at all-way stops, 1.5 s on a minor
// road), then go when clear; creeping to the junction edge meanwhile.
void Stepper::stop_signs(size_t i, double t, Command& c) {
  Driver& d = drivers_[i];
  const double fs = d.s + d.front;
  for (auto& ss : d.segs[d.seg].stop_signs) {
    const double gap = ss.arc - fs;
    if (ss.served || gap < -6.0 || gap > 80.0) continue;
    const ConnectorInfo* ci = town_.connector(ss.connector);
    const bool all_way = ci && town_.junctions[static_cast<size_t>(ci->junction)].control == Control::AllWayStop;
    const double conn_start = gap + 3.5;  // the line lies 3-4 m before the junction edge
    if (!ss.creeping) c.stop(gap, "stop sign");
    else c.stop(conn_start - 0.5, "stop sign: creeping"), c.v0 = std::min(c.v0, 1.0);
    if (!(d.v < 0.05 && (ss.creeping || gap < 1.0))) continue;
    if (ss.arrived < 0.0) ss.arrived = t;
    ss.waited += kLogDt;
    const bool clear = stop_sign_clear(i, ss, ci, all_way);
    const double wait = all_way ? 1.0 : 1.5;
    if (ss.waited >= wait && clear) {
      ss.served = true, ss.served_at = t;
      if (d.spec->is_ego) ++out_.expert.stop_signs;
    } else if (ss.waited >= wait + 1.0 && !ss.creeping && conn_start > 1.5) {
      ss.creeping = true;
      if (d.spec->is_ego) ++out_.expert.creeps;
    }
  }
}

// Clear to go from a stop sign: nobody inside a conflicting connector; on a minor road no
// priority traffic due within the critical gap; at an all-way stop nobody who stopped
// earlier still waiting, and nobody rolling up close.
bool Stepper::stop_sign_clear(size_t i, const Segment::StopSign& ss, const ConnectorInfo* ci, bool all_way) const {
  if (!ci) return true;
  for (MapId other : ci->conflicts) {
    const auto it = on_connector_.find(other);
    if (it == on_connector_.end()) continue;
    for (int j : it->second) {
      const Approach& aj = approach_[static_cast<size_t>(j)];
      const Driver& dj = drivers_[static_cast<size_t>(j)];
      if (aj.inside) return false;
      // Released in the last 2 s, at the junction and not in yet: it goes first (two
      // released at once would meet). One released but held since blocks nobody for long.
      for (const auto& os : dj.segs[dj.seg].stop_signs)
        if (os.connector == other && os.served && cur_t_ - os.served_at < 2.0 && aj.dist < 8.0) return false;
      if (!all_way) {
        // From a standstill a car needs longer to clear the junction than one rolling
        // through: the gap it wants is 2 s longer (a two-way stop's 6-7 s in traffic manuals).
        // A priority car standing at the junction's edge may pull away at any moment.
        if (yields_to(ss.connector, other) && ((aj.eta < drivers_[i].spec->style.critical_gap + 2.0 && dj.v > 0.5) || aj.dist < 6.0)) return false;
        continue;
      }
      for (const auto& os : dj.segs[dj.seg].stop_signs)
        if (os.connector == other && !os.served && os.arrived >= 0.0 && os.arrived < ss.arrived) return false;
      if (aj.dist < 8.0 && dj.v > 1.0) return false;
    }
  }
  return true;
}

// Right of way: hold at the junction edge for conflicting traffic with priority (unless
// a stop sign decides there, or it is too close to stop). Returns whether it holds.
bool Stepper::give_way(size_t i, double t, Command& c, bool may_commit) const {
  const Driver& d = drivers_[i];
  const Approach& me = approach_[i];
  if (!me.id || me.inside) return false;
  for (const auto& ss : d.segs[d.seg].stop_signs)
    if (ss.connector == me.id) return false;
  const bool committed = may_commit && me.dist < d.v * d.v / (2.0 * 3.0) + 0.5 && d.v > 2.0;
  const ConnectorInfo* ci = town_.connector(me.id);
  if (!ci || committed || me.dist >= 40.0) return false;
  bool yielding = false;
  // Whoever is already inside a conflicting connector is let through whatever its rank;
  // higher-rank traffic (not held at red) is also waited for while it is due within the gap.
  for (MapId other : ci->conflicts) {
    const auto it = on_connector_.find(other);
    if (it == on_connector_.end()) continue;
    const auto* lc = map_.lane_connector(other);
    const bool due_counts = yields_to(me.id, other) && !(lc && lc->has_traffic_light() && light_at(spec_, other, t) == scene::LightStatus::Red);
    for (int j : it->second) {
      const Approach& aj = approach_[static_cast<size_t>(j)];
      const double my_eta = me.dist / std::max(d.v, 1.0);
      if (aj.inside || (due_counts && aj.eta < d.spec->style.critical_gap + std::min(my_eta, 3.0) && drivers_[static_cast<size_t>(j)].v > 0.5)) yielding = true;
    }
  }
  if (yielding) c.stop(me.dist - 1.0, "giving way");
  return yielding;
}

// The acceleration: the stops braked for, the free-road term at the final desired speed,
// then comfort (the expert's limits lie inside nuPlan's bounds).
double Stepper::resolve(size_t i, const Command& c) const {
  const Driver& d = drivers_[i];
  const bool is_ego = d.spec->is_ego;
  double a_cmd = c.a;
  const double stop_decel = is_ego ? 1.0 : 1.5;
  for (double gap : c.stops) {
    const double dist = gap - 0.3;
    if (dist > 150.0) continue;
    if (dist <= 0.05) {
      a_cmd = std::min(a_cmd, d.v > 0.05 ? -4.0 : -d.v / kLogDt);
      continue;
    }
    const double v_t = std::sqrt(2.0 * stop_decel * dist);
    a_cmd = std::min(a_cmd, d.v > v_t ? -d.v * d.v / (2.0 * dist) : (v_t - d.v) / 0.5);
  }
  a_cmd = std::min(a_cmd, std::max(-2.0, d.spec->style.accel * (1.0 - std::pow(d.v / c.v0, 4))));  // v0 may have dropped
  const double jerk = is_ego ? 2.8 : 6.0;
  const double a_lo = is_ego ? -3.8 : -5.0, a_hi = is_ego ? 1.5 : 2.5;
  a_cmd = std::clamp(a_cmd, a_lo, a_hi);
  // Release the brake as the speed runs out (|a| <= sqrt(j v)), so the stop itself is inside the jerk limit.
  if (is_ego && a_cmd < 0.0) a_cmd = std::max(a_cmd, -std::sqrt(jerk * d.v));
  return std::clamp(a_cmd, d.a - jerk * kLogDt, d.a + jerk * kLogDt);
}

void Stepper::integrate(double t) {
  for (size_t i = 0; i < drivers_.size(); ++i) {
    Driver& d = drivers_[i];
    if (d.gone) continue;
    double v1 = d.v + accel_[i] * kLogDt;
    double a = accel_[i];
    if (v1 <= 0.0) {
      v1 = 0.0;
      a = 0.0;  // at standstill the brake holds: no jerk carried over
    }
    d.s += 0.5 * (d.v + v1) * kLogDt;
    d.v = v1;
    d.a = a;
    d.nudge += d.nudge_rate * kLogDt;
    if (d.leans_into_bends) {  // critically damped towards the bend's target: a smooth heading
      constexpr double w = kBendOmega;
      d.bend_rate += (w * w * (bend_target(d, town_.lane_width) - d.bend) - 2.0 * w * d.bend_rate) * kLogDt;
      d.bend += d.bend_rate * kLogDt;
    }
    if (d.s + d.front >= d.path().length() - 0.5) {
      if (d.spec->is_ego) throw std::invalid_argument("world: the ego reached the end of its route at t = " + std::to_string(t) + " s");
      d.gone = true;  // agents leave the map
    }
  }
}

// Pedestrians walk their scripts on their own clocks, which stop while a vehicle stands in
// the way of the next step (0.9 m on, within 0.3 m of its box): nobody walks into a car.
void Stepper::walk_pedestrians() {
  for (size_t p = 0; p < spec_.pedestrians.size(); ++p) {
    const PedestrianSpec& ps = spec_.pedestrians[p];
    if (ps.start_when_ego_within && ped_clock_[p] == 0.0 && !ps.points.empty() &&
        !near(pose_[ego_].point(), ps.points.front(), *ps.start_when_ego_within))
      continue;
    const Point q0 = ped_now_[p], q1 = pedestrian(p, 0.5);
    const double step = scene::distance(q0, q1);
    bool blocked = false;
    if (step > 0.05) {
      const Point probe = q0 + (0.9 / step) * (q1 - q0);
      for (size_t i = 0; i < drivers_.size() && !blocked; ++i) {
        const Driver& d = drivers_[i];
        if (d.gone || !near(centre_[i], probe, 0.5 * d.length + 1.5)) continue;
        const Point r = scene::to_local({centre_[i].x, centre_[i].y, pose_[i].heading}, probe);
        blocked = std::abs(r.x) < 0.5 * d.length + 0.3 && std::abs(r.y) < 0.5 * d.width + 0.3;
      }
    }
    if (!blocked) ped_clock_[p] += kLogDt;
  }
}

}  // namespace

SimulatedWorld simulate(const Town& town, const scene::Map& map, const WorldSpec& spec, const GiveUp& give_up) {
  return Stepper(town, map, spec).run(give_up);
}

}  // namespace hoplan::synth
