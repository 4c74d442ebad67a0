#include "host/drive/route_path.h"

#include "host/scene/vehicle.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>
#include <string>
#include <unordered_map>

namespace hoplan::drive {

using scene::MapId;

double element_length(const scene::Map& map, MapId id) {
  const scene::Polyline* b = map.baseline(id);
  return b ? scene::polyline_length(*b) : 0.0;
}

std::optional<double> speed_limit(const scene::Map& map, MapId id) {
  if (const auto* l = map.lane(id)) return l->speed_limit;
  if (const auto* c = map.lane_connector(id)) return c->speed_limit;
  return std::nullopt;
}

MapId roadblock_of(const scene::Map& map, MapId id) {
  if (const auto* l = map.lane(id)) return l->roadblock_id;
  if (const auto* c = map.lane_connector(id)) return c->roadblock_connector_id;
  return 0;
}
std::vector<MapId> outgoing_edges(const scene::Map& map, MapId id) {
  if (const auto* l = map.lane(id)) return l->outgoing;
  if (const auto* c = map.lane_connector(id)) return {c->to_lane};
  return {};
}

namespace {
double start_curvature(const scene::Map& map, MapId id) {
  const scene::Polyline* b = map.baseline(id);
  if (!b || b->size() < 3) return 0.0;
  const scene::Pose p0 = scene::pose_at(*b, 0.0), p1 = scene::pose_at(*b, std::min(5.0, scene::polyline_length(*b)));
  return std::abs(scene::wrap_angle(p1.heading - p0.heading));
}
}  // namespace

MapId locate(const scene::Map& map, const scene::Pose& pose, std::span<const MapId> route) {
  // A route has tens of roadblocks: a scan, where a set would allocate per call.
  auto in_route = [&](MapId id) { return std::find(route.begin(), route.end(), id) != route.end(); };
  MapId best = 0;
  double best_cost = INFINITY;
  thread_local std::vector<scene::MapObjectRef> near;  // kept: locate runs every planner step
  for (scene::Layer layer : {scene::Layer::Lane, scene::Layer::LaneConnector}) {
    map.objects_near(pose.point(), 10.0, layer, near);
    for (const auto& ref : near) {
      const MapId id = map.id_of(ref);
      const scene::Polyline& b = *map.baseline(id);
      const auto pr = scene::project(b, pose.point());
      const double dh = std::abs(scene::wrap_angle(scene::pose_at(b, pr.arc).heading - pose.heading));
      if (dh > 1.2) continue;
      const bool inside = scene::contains(map.polygon_of(ref), pose.point());
      const double cost = (inside ? 0.0 : 3.0 + pr.distance) + dh + (in_route(roadblock_of(map, id)) ? 0.0 : 5.0);
      if (cost < best_cost) best_cost = cost, best = id;
    }
  }
  return best;
}

std::vector<MapId> route_elements(const scene::Map& map, MapId start, const std::vector<MapId>& route, double min_length) {
  std::vector<MapId> out{start};
  double length = element_length(map, start);
  auto route_index = [&](MapId id) {
    const auto it = std::find(route.begin(), route.end(), roadblock_of(map, id));
    return it == route.end() ? -1 : static_cast<int>(it - route.begin());
  };
  while (length < min_length && out.size() < 64) {
    const std::vector<MapId> next = outgoing_edges(map, out.back());
    if (next.empty()) break;
    const int here = route_index(out.back());
    MapId pick = 0;
    // The next roadblock of the route if an edge leads there, else the straightest edge.
    if (here >= 0)
      for (MapId n : next)
        if (route_index(n) == here + 1) pick = n;
    if (!pick) {
      double best = INFINITY;
      for (MapId n : next)
        if (const double c = start_curvature(map, n); c < best) best = c, pick = n;
    }
    out.push_back(pick);
    length += element_length(map, pick);
  }
  return out;
}

double RouteFollower::update(const scene::Map& map, const std::vector<MapId>& route, const scene::Pose& ego, const Settings& st,
                             const char* who) {
  element_ = locate(map, ego, route);
  if (!element_) throw std::runtime_error(std::string(who) + ": the ego is on no lane");
  const auto& els = path_.elements();
  const bool on_path = planned_ && std::find(els.begin(), els.end(), element_) != els.end();
  const double windowed = planned_ ? path_.project_near(ego.point(), arc_, st.search_back, st.search_ahead).arc : 0.0;
  auto full = [&] { return path_.project_near(ego.point(), 0.5 * path_.length(), path_.length(), path_.length()).arc; };
  if (!on_path || path_.length() - windowed < st.replan_within) {
    path_ = scene::Path(map, route_elements(map, element_, route, element_length(map, element_) + st.plan_beyond));
    planned_ = true;
    arc_ = full();
  } else {
    // A jump means the window missed the ego (e.g. the path doubles back): search it all.
    arc_ = std::abs(windowed - arc_) > 20.0 ? full() : windowed;
  }
  return arc_;
}

LightStatusMap light_status_map(std::span<const scene::TrafficLight> lights) {
  LightStatusMap status;
  for (const auto& l : lights) status[l.lane_connector_id] = l.status;
  return status;
}

std::vector<double> red_stop_arcs(const scene::Path& path, const LightStatusMap& status) {
  std::vector<double> stops;
  for (size_t k = 0; k < path.elements().size(); ++k)
    if (auto it = status.find(path.elements()[k]); it != status.end() && it->second == scene::LightStatus::Red)
      stops.push_back(path.element_start(k));
  return stops;
}

std::vector<double> red_stop_arcs(const scene::Path& path, std::span<const scene::TrafficLight> lights) {
  return red_stop_arcs(path, light_status_map(lights));
}

std::vector<scene::TrackedObject> objects_within(std::span<const scene::TrackedObject> objects, scene::Point p, double radius) {
  std::vector<scene::TrackedObject> out;
  for (const auto& o : objects)
    if (scene::distance(o.center.point(), p) < radius) out.push_back(o);
  return out;
}

double idm_acceleration(const IdmParameters& p, double v, double gap, double v_lead) {
  const double s_star = p.min_gap + v * p.headway + v * (v - v_lead) / (2.0 * std::sqrt(p.accel_max * p.decel_max));
  const double s = std::max(gap, p.min_gap);
  const double a = p.accel_max * (1.0 - std::pow(v / std::max(p.target_velocity, 0.1), 4) - std::pow(s_star / s, 2));
  return std::clamp(a, -p.decel_max, p.accel_max);
}

Leader leader_on_path(const scene::Path& path, double s, double front, double half_width, const std::vector<scene::TrackedObject>& objects,
                      const std::vector<double>& stop_arcs, double horizon) {
  Leader best;
  const scene::Pose here = path.pose(s);
  for (const auto& o : objects) {
    if (scene::distance(o.center.point(), here.point()) > horizon + 10.0) continue;
    // The nearest corner of its box ahead within the corridor.
    double nearest = INFINITY;
    for (const scene::Point& c : o.corners()) {
      const auto pr = path.project_near(c, s, 2.0, horizon);
      if (pr.arc > s && std::abs(pr.lateral) < half_width + 0.2 && pr.arc < s + horizon) nearest = std::min(nearest, pr.arc);
    }
    const auto pc = path.project_near(o.center.point(), s, 2.0, horizon);
    if (pc.arc > s && std::abs(pc.lateral) < half_width + 0.5 * o.width) nearest = std::min(nearest, pc.arc - 0.5 * o.length);
    if (!std::isfinite(nearest)) continue;
    const double gap = nearest - s - front;
    if (gap < best.gap) {
      const double dh = scene::wrap_angle(o.center.heading - path.heading(std::min(nearest, path.length())));
      best = {gap, scene::is_agent(o.type) ? o.speed() * std::cos(dh) : 0.0};
    }
  }
  for (double a : stop_arcs) {
    const double gap = a - s - front;
    if (gap > -0.5 && gap < best.gap) best = {std::max(gap, 0.0), 0.0};
  }
  return best;
}

double curve_speed_limit(const scene::Path& path, double s0, double lat_max, double decel, double horizon) {
  const double end = std::min(path.length(), s0 + horizon);
  double v = INFINITY;
  for (double s = std::max(0.0, s0); s <= end; s += 1.0) {
    const double a = std::clamp(s - 0.75, 0.0, path.length()), b = std::clamp(s + 0.75, 0.0, path.length());
    if (!(b > a)) continue;
    const double k = std::abs(scene::wrap_angle(path.heading(b) - path.heading(a))) / (b - a);
    if (k < 1e-4) continue;
    v = std::min(v, std::sqrt(lat_max / k + 2.0 * decel * (s - s0)));
  }
  return v;
}

IdmProfile idm_profile(const scene::Path& path, double s0, double v0, const std::vector<scene::TrackedObject>& objects,
                       const std::vector<double>& stop_arcs, const IdmParameters& p, double dt, int n) {
  IdmProfile out;
  double arc = s0, v = v0;
  out.arc.push_back(0.0);
  out.speed.push_back(v);
  std::vector<scene::TrackedObject> moved = objects;
  for (int k = 1; k <= n; ++k) {
    // Agents move on at their current velocity over the horizon.
    for (std::size_t i = 0; i < moved.size(); ++i) {
      const double t = dt * (k - 1);
      moved[i].center.x = objects[i].center.x + objects[i].vx * t;
      moved[i].center.y = objects[i].center.y + objects[i].vy * t;
    }
    const Leader lead = leader_on_path(path, arc, scene::kPacifica.front_length, 0.5 * scene::kPacifica.width, moved, stop_arcs);
    const double a = idm_acceleration(p, v, lead.gap, lead.speed);
    arc = std::min(arc + v * dt, path.length());
    v = std::max(0.0, v + a * dt);
    out.arc.push_back(arc - s0);
    out.speed.push_back(v);
  }
  return out;
}

}  // namespace hoplan::drive
