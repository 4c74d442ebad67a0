// nuplan-devkit's IDMPlanner, ported (host/planners/idm_planner.h says what it does).
#include "host/planners/idm_planner.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>
#include <utility>

#include "host/planners/planners.h"
#include "host/drive/route_path.h"

namespace hoplan::planners {

namespace devkit_idm {

using scene::MapId;
using scene::Point;
using scene::Pose;

EdgePath::EdgePath(std::vector<Pose> states) {
  line_.reserve(states.size());
  for (const Pose& s : states) line_.push_back(s.point());
  // create_path_from_se2: state i is kept unless the step to i + 1 is ~0 (np.isclose's
  // 1e-8); zip against the n - 1 steps drops the last state.
  double arc = 0.0;
  for (size_t i = 0; i + 1 < states.size(); ++i) {
    const double step = scene::distance(line_[i], line_[i + 1]);
    if (!(std::abs(step) <= 1e-8)) {
      states_.push_back(states[i]);
      progress_.push_back(arc);
    }
    arc += step;
  }
  // Where that leaves one state (a single two-vertex baseline: the devkit's assertion
  // would stop the simulation), hoplan keeps the last.
  if (states_.size() == 1 && !states.empty() && scene::distance(line_.back(), line_.front()) > 1e-8) {
    states_.push_back(states.back());
    progress_.push_back(arc);
  }
  if (states_.size() < 2) throw std::invalid_argument("IDM planner: the route's path has fewer than two distinct states");
}

double EdgePath::clamp(double progress) const { return std::clamp(progress, start_progress(), end_progress()); }

Pose EdgePath::state_at(double progress) const {
  const double s = clamp(progress);
  const size_t i = std::min<size_t>(std::upper_bound(progress_.begin(), progress_.end(), s) - progress_.begin(), progress_.size() - 1);
  const size_t a = i - 1;  // progress_[a] <= s <= progress_[i]
  const double span = progress_[i] - progress_[a];
  const double t = span > 0.0 ? (s - progress_[a]) / span : 0.0;
  const Pose& p = states_[a];
  const Pose& q = states_[i];
  // AngularInterpolator: unwrapped, so consecutive headings differ by at most pi.
  return {p.x + t * (q.x - p.x), p.y + t * (q.y - p.y), scene::wrap_angle(p.heading + t * scene::wrap_angle(q.heading - p.heading))};
}

double EdgePath::project(Point p) const { return scene::project(line_, p).arc; }

scene::Polyline EdgePath::trim(double start, double end) const {
  auto first_after = std::upper_bound(progress_.begin(), progress_.end(), start);
  if (first_after == progress_.end()) return {states_[states_.size() - 2].point(), states_.back().point()};
  auto last_before = std::lower_bound(progress_.begin(), progress_.end(), end);
  if (last_before == progress_.begin()) return {states_[0].point(), states_[1].point()};
  scene::Polyline out{state_at(start).point()};
  for (auto it = first_after; it < last_before; ++it) out.push_back(states_[it - progress_.begin()].point());
  out.push_back(state_at(end).point());
  return out;
}

std::vector<Pose> discrete_baseline(const scene::Polyline& b) {
  std::vector<Pose> out;
  out.reserve(b.size());
  for (size_t i = 0; i < b.size(); ++i) {
    const size_t j = i + 1 < b.size() ? i : i - 1;  // the last repeats the one before
    out.push_back({b[i].x, b[i].y, std::atan2(b[j + 1].y - b[j].y, b[j + 1].x - b[j].x)});
  }
  return out;
}

std::vector<MapId> interior_edges(const scene::Map& map, MapId id) {
  if (const auto* r = map.roadblock(id)) return r->lanes;
  if (const auto* c = map.roadblock_connector(id)) return c->lane_connectors;
  return {};
}

namespace {

const scene::Polygon* edge_polygon(const scene::Map& map, MapId edge) {
  if (const auto* l = map.lane(edge)) return &l->polygon;
  if (const auto* c = map.lane_connector(edge)) return &c->polygon;
  return nullptr;
}
// The roadblocks of the route the map has (the devkit keeps a None for any other and
// skips it when it lists the candidate edges).
std::vector<MapId> known_roadblocks(const scene::Map& map, const std::vector<MapId>& route) {
  std::vector<MapId> out;
  for (MapId id : route)
    if (map.roadblock(id) || map.roadblock_connector(id)) out.push_back(id);
  return out;
}
std::set<MapId> candidate_edges(const scene::Map& map, const std::vector<MapId>& route) {
  std::set<MapId> out;
  for (MapId id : route)
    for (MapId e : interior_edges(map, id)) out.insert(e);
  return out;
}

}  // namespace

MapId starting_edge(const scene::Map& map, const std::vector<MapId>& route_in, const scene::EgoState& ego) {
  const std::vector<MapId> route = known_roadblocks(map, route_in);
  if (route.empty()) throw std::invalid_argument("IDM planner: no roadblock of the route is in the map");
  const Pose center = scene::center_pose(ego.rear_axle);
  const auto foot = scene::footprint(ego.rear_axle);
  // The first two roadblocks (hoplan's extension: a route of one roadblock, where the
  // devkit's assertion stops the simulation, is searched in that one).
  std::vector<MapId> edges = interior_edges(map, route[0]);
  if (route.size() > 1)
    for (MapId e : interior_edges(map, route[1])) edges.push_back(e);
  MapId best = 0;
  double closest = INFINITY;
  for (MapId e : edges) {
    const scene::Polygon* poly = edge_polygon(map, e);
    if (!poly) continue;
    if (scene::contains(*poly, center.point())) return e;
    if (const double d = scene::convex_distance(foot, *poly); d < closest) closest = d, best = e;
  }
  if (!best) throw std::invalid_argument("IDM planner: no starting edge in the route's first two roadblocks");
  return best;
}

RoutePlan breadth_first_route(const scene::Map& map, MapId start, const std::vector<MapId>& route_in) {
  const std::vector<MapId> route = known_roadblocks(map, route_in);
  if (route.empty()) throw std::invalid_argument("IDM planner: no roadblock of the route is in the map");
  const std::set<MapId> candidates = candidate_edges(map, route);
  // The target depth counts the route's roadblocks from the starting edge's.
  const size_t offset = route.size() > 1 && drive::roadblock_of(map, start) == route[1] ? 1 : 0;
  const int target_depth = static_cast<int>(route.size() - offset);
  const MapId target = route.back();

  // Level-order search; parents are keyed by (edge, depth) as the devkit keys "id_depth".
  std::deque<std::optional<MapId>> queue{start, std::nullopt};
  std::map<std::pair<MapId, int>, MapId> parent;
  MapId end_edge = start;
  int end_depth = 1, depth = 1;
  bool found = false;
  while (!queue.empty()) {
    const std::optional<MapId> current = queue.front();
    queue.pop_front();
    if (depth > target_depth) break;
    if (!current) {
      ++depth;
      queue.push_back(std::nullopt);
      if (!queue.front()) break;
      continue;
    }
    if (drive::roadblock_of(map, *current) == target && depth == target_depth) {
      end_edge = *current, end_depth = depth, found = true;
      break;
    }
    for (MapId next : drive::outgoing_edges(map, *current))
      if (candidates.count(next)) {
        queue.push_back(next);
        parent[{next, depth + 1}] = *current;
        end_edge = next, end_depth = depth + 1;
      }
  }
  RoutePlan plan;
  plan.found = found;
  plan.edges.push_back(end_edge);
  for (int d = end_depth; d > 1; --d) {
    const auto it = parent.find({plan.edges.back(), d});
    if (it == parent.end()) break;
    plan.edges.push_back(it->second);
  }
  std::reverse(plan.edges.begin(), plan.edges.end());
  return plan;
}

std::vector<Occupant> occupancy_map(const scene::EgoState& ego, const std::vector<scene::TrackedObject>& objects,
                                    std::span<const scene::TrafficLight> lights, const scene::Map& map,
                                    const std::vector<MapId>& route_edges_in, double radius) {
  std::vector<Occupant> out;
  const Point center = scene::center_of(ego.rear_axle);
  // Keyed by track token: a token seen twice is one entry (the later), as in a dict.
  std::map<std::string, size_t> by_token;
  for (const auto& o : objects) {
    if (!(scene::distance(center, o.center.point()) < radius)) continue;
    const auto c = o.corners();
    Occupant e{scene::Polygon(c.begin(), c.end()), false, scene::is_agent(o.type), o.speed(), o.center.heading};
    if (auto it = by_token.find(o.track_token); it != by_token.end()) {
      out[it->second] = std::move(e);
    } else {
      by_token[o.track_token] = out.size();
      out.push_back(std::move(e));
    }
  }
  const std::set<MapId> route_edges(route_edges_in.begin(), route_edges_in.end());
  for (const auto& l : lights)
    if (l.status == scene::LightStatus::Red && route_edges.count(l.lane_connector_id))
      if (const auto* c = map.lane_connector(l.lane_connector_id)) out.push_back({c->polygon, true, false, 0.0, 0.0});
  return out;
}

Lead leading_object(const EdgePath& path, double progress, const Pose& center, const std::vector<Occupant>& occupants, double lookahead,
                    const scene::VehicleParameters& vehicle) {
  const auto foot = scene::box_corners(center, vehicle.length(), vehicle.width);
  const double start = path.clamp(progress);
  const double end = std::max(path.start_progress(), std::min(progress + lookahead, path.end_progress()));
  const scene::Polyline ahead = path.trim(start, end);
  const double r = 0.5 * vehicle.width;
  // The buffer's square caps: r x 2r boxes beyond each end (the round buffer covers the rest).
  auto cap = [&](Point end_point, Point outward) {
    const double n = scene::norm(outward);
    const Point u = n > 0.0 ? (1.0 / n) * outward : Point{1.0, 0.0};
    const Point mid = end_point + (0.5 * r) * u;
    return scene::box_corners({mid.x, mid.y, std::atan2(u.y, u.x)}, r, 2.0 * r);
  };
  const size_t n = ahead.size();
  const auto cap_start = cap(ahead[0], ahead[0] - ahead[1]);
  const auto cap_end = cap(ahead[n - 1], ahead[n - 1] - ahead[n - 2]);
  const Occupant* nearest = nullptr;
  double nearest_distance = INFINITY;
  for (const auto& o : occupants) {
    const double d = scene::convex_distance(foot, o.polygon);
    const bool meets = d == 0.0 || scene::polyline_polygon_distance(ahead, o.polygon) <= r ||
                       scene::convex_distance(cap_start, o.polygon) == 0.0 || scene::convex_distance(cap_end, o.polygon) == 0.0;
    if (meets && d < nearest_distance) nearest_distance = d, nearest = &o;
  }
  if (!nearest) return {path.end_progress() - progress, 0.0, 0.5 * vehicle.length()};  // free road: the path's end
  if (nearest->red_light || !nearest->agent) return {nearest_distance, 0.0, 0.0};
  return {nearest_distance, nearest->speed * std::cos(scene::wrap_angle(nearest->heading - center.heading)), 0.0};
}

IdmStep idm_step(const Parameters& p, double v, const Lead& lead, double dt) {
  const double s_star = p.min_gap + v * p.headway + v * (v - lead.velocity) / (2.0 * std::sqrt(p.accel_max * p.decel_max));
  const double s_alpha = std::max(lead.progress - lead.length_rear, p.min_gap);
  const double a = p.accel_max * (1.0 - std::pow(v / p.target_velocity, 4) - std::pow(s_star / s_alpha, 2));
  return {dt * v, std::max(v + dt * std::clamp(a, -p.decel_max, p.accel_max), 0.0)};
}

}  // namespace devkit_idm

namespace {

class IdmPlanner : public sim::Planner {
 public:
  std::string name() const override { return "idm"; }
  const sim::PlannerStepReport* last_step_report() const override { return &report_; }
  void initialize(const sim::PlannerInitialization& init) override {
    init_ = init;
    planned_ = false;
    params_ = {};
    route_edges_.clear();
    for (scene::MapId id : init.route_roadblock_ids)
      for (scene::MapId e : devkit_idm::interior_edges(*init.map, id)) route_edges_.push_back(e);
  }
  sim::Trajectory compute_trajectory(const sim::PlannerInput& in) override {
    using namespace devkit_idm;
    const scene::Map& map = *init_.map;
    const scene::EgoState& ego = in.ego();
    report_.fallback.clear();
    if (!planned_) {
      plan_path(ego);
      // The devkit logs a warning and drives the longest route it found: named here.
      if (!route_found_) report_.fallback = "no lane path to the route's last roadblock: the longest route found";
    }
    const std::vector<Occupant> occupants = occupancy_map(ego, in.objects(), in.traffic_lights, map, route_edges_, params_.occupancy_radius);

    const scene::VehicleParameters& vehicle = scene::kPacifica;
    const double lookahead = std::abs(params_.target_velocity) * params_.interval * params_.samples;
    double progress = path_.project(scene::center_of(ego.rear_axle));
    double v = ego.vx;  // the centre's longitudinal speed is the rear axle's
    scene::Pose center = scene::center_pose(ego.rear_axle);
    std::vector<sim::TrajectoryPoint> pts{{in.time_us, scene::rear_axle_pose(path_.state_at(progress))}};
    for (int k = 1; k <= params_.samples; ++k) {
      const Lead lead = leading_object(path_, progress, center, occupants, lookahead, vehicle);
      const IdmStep step = idm_step(params_, v, lead, params_.interval);
      progress += step.progress;
      v = step.velocity;
      center = path_.state_at(progress);
      pts.push_back({in.time_us + static_cast<std::int64_t>(std::llround(k * params_.interval * 1e6)), scene::rear_axle_pose(center)});
    }
    return sim::Trajectory(std::move(pts));
  }

 private:
  void plan_path(const scene::EgoState& ego) {
    using namespace devkit_idm;
    const scene::Map& map = *init_.map;
    const scene::MapId start = starting_edge(map, init_.route_roadblock_ids, ego);
    const RoutePlan plan = breadth_first_route(map, start, init_.route_roadblock_ids);
    std::vector<scene::Pose> states;
    for (scene::MapId e : plan.edges) {
      const auto d = discrete_baseline(*map.baseline(e));
      states.insert(states.end(), d.begin(), d.end());
    }
    path_ = EdgePath(std::move(states));
    route_found_ = plan.found;
    const std::optional<double> limit = drive::speed_limit(map, plan.edges.front());
    const double target = limit && *limit > 0.0 ? *limit : params_.target_velocity;
    params_.target_velocity = std::max(target, ego.speed());
    planned_ = true;
  }

  sim::PlannerInitialization init_;
  sim::PlannerStepReport report_;
  bool route_found_ = true;
  devkit_idm::Parameters params_;
  std::vector<scene::MapId> route_edges_;
  devkit_idm::EdgePath path_;
  bool planned_ = false;
};

// hoplan's earlier IDM planner, kept beside the port for comparison: the route's lanes
// re-planned as the ego goes, agents moved on at constant velocity, the leader searched
// along the lane (docs/simulation.md).
class LaneIdmPlanner : public sim::Planner {
 public:
  std::string name() const override { return "idm_lane"; }
  void initialize(const sim::PlannerInitialization& init) override {
    init_ = init;
    follower_.reset();
    target_.reset();
  }
  sim::Trajectory compute_trajectory(const sim::PlannerInput& in) override {
    const scene::Map& map = *init_.map;
    const scene::EgoState& ego = in.ego();
    const double s = follower_.update(map, init_.route_roadblock_ids, ego.rear_axle, {150.0, 120.0, 30.0, 60.0}, "idm_lane");
    const scene::Path& path = follower_.path();
    const scene::MapId here = follower_.element();
    const std::vector<double> stops = drive::red_stop_arcs(path, in.traffic_lights);
    const auto nearby = drive::objects_within(in.objects(), ego.rear_axle.point(), 40.0);
    if (!target_) {
      double limit = drive::IdmParameters{}.target_velocity;
      if (const auto lim = drive::speed_limit(map, here); lim && *lim > 0.0) limit = *lim;
      target_ = std::max(limit, ego.speed());
    }
    drive::IdmParameters p;
    p.target_velocity = *target_;
    const drive::IdmProfile prof = drive::idm_profile(path, s, ego.vx, nearby, stops, p, 0.5, 16);
    std::vector<sim::TrajectoryPoint> pts{{in.time_us, ego.rear_axle}};
    for (int k = 1; k <= 16; ++k) pts.push_back({in.time_us + static_cast<std::int64_t>(k) * 500'000, path.pose(s + prof.arc[k])});
    return sim::Trajectory(std::move(pts));
  }

 private:
  sim::PlannerInitialization init_;
  drive::RouteFollower follower_;
  std::optional<double> target_;
};

}  // namespace

std::unique_ptr<sim::Planner> make_idm() { return std::make_unique<IdmPlanner>(); }
std::unique_ptr<sim::Planner> make_idm_lane() { return std::make_unique<LaneIdmPlanner>(); }

}  // namespace hoplan::planners
