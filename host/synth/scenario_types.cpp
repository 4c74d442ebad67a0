#include "host/synth/scenario_types.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <numbers>
#include <set>
#include <stdexcept>

#include "host/scene/vehicle.h"

namespace hoplan::synth {

using scene::MapId;
using scene::Point;
using scene::Pose;

std::string TokenSource::next() {
  std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  static const char* hex = "0123456789abcdef";
  std::string s(16, '0');
  for (int i = 0; i < 16; ++i) s[static_cast<size_t>(i)] = hex[(z >> (60 - 4 * i)) & 15];
  return s;
}

namespace {

double lane_length(const scene::Map& map, MapId id) {
  const scene::Polyline* b = map.baseline(id);
  return b ? scene::polyline_length(*b) : 0.0;
}

std::vector<MapId> roadblocks_of(const scene::Map& map, const std::vector<MapId>& route) {
  std::vector<MapId> out;
  for (MapId id : route) {
    MapId rb = 0;
    if (const auto* l = map.lane(id)) rb = l->roadblock_id;
    else if (const auto* c = map.lane_connector(id)) rb = c->roadblock_connector_id;
    if (out.empty() || out.back() != rb) out.push_back(rb);
  }
  return out;
}

struct Builder {
  const Town& town;
  const scene::Map& map;
  std::mt19937_64& rng;
  TokenSource& tokens;
  const TrafficParams& traffic;
  ScenarioPlan plan;
  std::vector<std::array<Point, 4>> occupied;  // boxes placed so far (t = 0)

  double uniform(double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); }
  int integer(int a, int b) { return std::uniform_int_distribution<int>(a, b)(rng); }
  bool chance(double p) { return uniform(0.0, 1.0) < p; }
  template <class T>
  const T& pick(const std::vector<T>& v) { return v[static_cast<size_t>(integer(0, static_cast<int>(v.size()) - 1))]; }
  // The lane at the kerb (the rightmost) of its roadblock.
  bool kerb_lane(const scene::Lane& l) const { return l.lane_index + 1 == static_cast<int>(map.roadblock(l.roadblock_id)->lanes.size()); }
  // A neighbour of lane `l` in its roadblock (of two or more lanes): the only one at either
  // edge, else left or right at random.
  MapId neighbour_lane(const scene::Lane& l) {
    const auto& lanes = map.roadblock(l.roadblock_id)->lanes;
    const int idx = l.lane_index;
    const int target = idx + 1 < static_cast<int>(lanes.size()) && (idx == 0 || chance(0.5)) ? idx + 1 : idx - 1;
    return lanes[static_cast<size_t>(target)];
  }

  // Random walk on from the end of `route` until it is `length` metres long (or the town ends).
  // Long vehicles go straight where they can: a 10-13 m box turning on a lane's centreline
  // sweeps over the next lane and the kerb.
  void extend(std::vector<MapId>& route, double length, bool long_vehicle = false) {
    double total = route_length(route);
    for (int guard = 0; guard < 60 && total < length; ++guard) {
      const scene::Lane* last = map.lane(route.back());
      if (!last || last->outgoing.empty()) break;
      std::vector<double> wts;
      for (MapId c : last->outgoing) {
        const ConnectorInfo* ci = town.connector(c);
        const bool straight = ci && ci->turn == Turn::Straight;
        wts.push_back(straight ? (long_vehicle ? 1000.0 : 2.0) : 1.0);
      }
      std::discrete_distribution<size_t> pickc(wts.begin(), wts.end());
      const MapId c = last->outgoing[pickc(rng)];
      route.push_back(c);
      route.push_back(map.lane_connector(c)->to_lane);
      total += lane_length(map, c) + lane_length(map, route.back());
    }
  }
  bool goes_straight(const std::vector<MapId>& route) const {
    for (MapId id : route)
      if (const ConnectorInfo* ci = town.connector(id); ci && ci->turn != Turn::Straight) return false;
    return true;
  }
  // A route that reaches `element` (a lane or connector) `before` metres after its start:
  // walked back through incoming connectors, then on at random. Returns the route and the
  // start arc.
  std::pair<std::vector<MapId>, double> route_to(MapId element, double before, double after = 700.0) {
    std::vector<MapId> back{element};
    double have = 0.0;
    if (const auto* c = map.lane_connector(element)) back.insert(back.begin(), c->from_lane), have = lane_length(map, c->from_lane);
    for (int guard = 0; guard < 30 && have < before + 5.0; ++guard) {
      const scene::Lane* first = map.lane(back.front());
      if (!first || first->incoming.empty()) break;
      const MapId c = pick(first->incoming);
      back.insert(back.begin(), c);
      back.insert(back.begin(), map.lane_connector(c)->from_lane);
      have += lane_length(map, c) + lane_length(map, back.front());
    }
    const double start = have - before;
    if (start < 0.0) throw std::invalid_argument("no room behind the focus");
    if (map.lane_connector(back.back())) back.push_back(map.lane_connector(back.back())->to_lane);
    extend(back, after + before);
    return {back, start};
  }
  // The route from the lane where arc s (from the route's start) falls, and the arc on it.
  std::pair<std::vector<MapId>, double> from_arc(const std::vector<MapId>& r, double s) const {
    double start = 0.0;
    for (size_t k = 0; k < r.size(); ++k) {
      const double len = lane_length(map, r[k]);
      if (s < start + len || k + 1 == r.size()) {
        if (map.lane(r[k])) return {std::vector<MapId>(r.begin() + static_cast<long>(k), r.end()), s - start};
        if (k + 1 < r.size()) return {std::vector<MapId>(r.begin() + static_cast<long>(k) + 1, r.end()), 1.0};
      }
      start += len;
    }
    return {r, s};
  }
  VehicleSpec* car_ahead(const std::vector<MapId>& r, double s_center, double v, double length = 0.0) {
    auto [sub, arc] = from_arc(r, s_center);
    return car(sub, arc, v, length);
  }
  double route_length(const std::vector<MapId>& r) const {
    double total = 0.0;
    for (MapId id : r) total += lane_length(map, id);
    return total;
  }

  // A driver's style, and the share of the limit it cruises at (its desired speed).
  DrivingStyle style(bool ego, double& speed_factor) {
    DrivingStyle s;
    s.headway = ego ? uniform(1.0, 1.8) : uniform(0.9, 1.8);
    s.min_gap = uniform(1.8, 2.8);
    s.accel = ego ? uniform(0.9, 1.4) : uniform(1.0, 2.0);
    s.decel = ego ? uniform(1.4, 2.0) : uniform(1.6, 2.6);
    s.critical_gap = ego ? uniform(4.0, 5.5) : uniform(3.5, 5.0);
    speed_factor = ego ? uniform(0.85, 1.0) : uniform(0.8, 1.05);
    return s;
  }
  double limit_at(MapId lane) const {
    const auto* l = map.lane(lane);
    return l && l->speed_limit ? *l->speed_limit : 11.0;
  }
  std::array<Point, 4> box_at(const std::vector<MapId>& route, double s_center, double length, double width) {
    const scene::Path p(map, {route.front()});
    const Pose q = p.pose(std::min(s_center, p.length()));
    return scene::box_corners({q.x, q.y, q.heading}, length, width);
  }
  bool free_at(const std::array<Point, 4>& b, double margin = 1.0) const {
    for (const auto& o : occupied)
      if (scene::convex_distance(b, o) < margin) return false;
    return true;
  }

  VehicleSpec& ego(std::vector<MapId> r, double s_rear, double v) {
    VehicleSpec e;
    e.token = tokens.next();
    e.is_ego = true;
    double factor = 1.0;
    e.style = style(true, factor);
    e.route = std::move(r);
    e.s0 = s_rear, e.v0 = safe_start_speed(map, e.route, s_rear, v, true);
    // The fastest limit on the route scaled by the style; the limits along it cap the rest.
    e.desired_speed = limit_at(e.route.front()) * factor;
    for (MapId id : e.route)
      if (map.lane(id)) e.desired_speed = std::max(e.desired_speed, limit_at(id) * factor);
    occupied.push_back(box_at(e.route, s_rear + scene::kPacifica.center_offset(), scene::kPacifica.length(), scene::kPacifica.width));
    plan.world.vehicles.push_back(std::move(e));
    return plan.world.vehicles.back();
  }
  // A vehicle centred at arc s_center of its first lane, unless that spot is taken.
  VehicleSpec* car(std::vector<MapId> r, double s_center, double v, double length = 0.0) {
    VehicleSpec c;
    c.token = tokens.next();
    c.route = std::move(r);
    c.length = length > 0.0 ? length : uniform(4.3, 5.2);
    c.width = c.length > 7.0 ? 2.55 : uniform(1.8, 2.05);
    c.height = c.length > 7.0 ? 3.2 : uniform(1.4, 1.9);
    double factor = 1.0;
    c.style = style(false, factor);
    if (c.length > 7.0) factor = uniform(0.6, 0.8);  // a truck or a bus
    else if (chance(traffic.slow_drivers)) factor = uniform(0.45, 0.65);
    c.desired_speed = limit_at(c.route.front()) * factor;
    if (s_center < 0.5 * c.length + 1.0 || s_center > lane_length(map, c.route.front()) - 0.5 * c.length) return nullptr;
    const auto b = box_at(c.route, s_center, c.length, c.width);
    if (!free_at(b)) return nullptr;
    c.s0 = s_center, c.v0 = safe_start_speed(map, c.route, s_center, v, false);
    occupied.push_back(b);
    plan.world.vehicles.push_back(std::move(c));
    return &plan.world.vehicles.back();
  }
  void pedestrian(std::vector<double> times, std::vector<Point> points) {
    PedestrianSpec p;
    p.token = tokens.next();
    p.times = std::move(times);
    p.points = std::move(points);
    plan.world.pedestrians.push_back(std::move(p));
  }
  void fixed(Pose centre, scene::ObjectType type, double length, double width, double height) {
    StaticSpec s;
    s.token = tokens.next();
    s.type = type, s.pose = centre, s.length = length, s.width = width, s.height = height;
    occupied.push_back(scene::box_corners(centre, length, width));
    plan.world.statics.push_back(s);
  }

  // ---- the town around the ego
  // Signal plans for every signalised junction near the ego, random offsets.
  void signals(Point around, double radius) {
    for (const auto& j : town.junctions)
      if (j.control == Control::Signal && scene::distance(j.center, around) < radius && !signalled.count(j.intersection)) {
        std::vector<double> g;
        for (size_t i = 0; i < j.signal_groups.size(); ++i) g.push_back(uniform(10.0, 20.0));
        add_signal_plan(plan.world, j, uniform(0.0, 100.0), g, plan.world.duration_s + 5.0);
        signalled.insert(j.intersection);
      }
  }
  std::set<MapId> signalled;
  // A plan for `connector`'s junction in which its group's green ends at t_switch (or, with to_green, begins then).
  void signal_timed(MapId connector, double t_switch, bool to_green) {
    const ConnectorInfo* ci = town.connector(connector);
    if (!ci) return;
    const JunctionInfo& j = town.junctions[static_cast<size_t>(ci->junction)];
    if (j.control != Control::Signal || signalled.count(j.intersection)) return;
    size_t g = 0;
    for (size_t i = 0; i < j.signal_groups.size(); ++i)
      if (std::find(j.signal_groups[i].begin(), j.signal_groups[i].end(), connector) != j.signal_groups[i].end()) g = i;
    std::vector<double> greens;
    for (size_t i = 0; i < j.signal_groups.size(); ++i) greens.push_back(uniform(12.0, 20.0));
    double before = 0.0;  // cycle time before group g's green starts
    for (size_t i = 0; i < g; ++i) before += greens[i] + (kYellowS + kAllRedS);
    const double green_start = to_green ? t_switch : t_switch - greens[g];
    add_signal_plan(plan.world, j, green_start - before, greens, plan.world.duration_s + 5.0);
    signalled.insert(j.intersection);
  }

  // Vehicles on every lane within `radius` of the centre; density scales the spacing.
  void traffic_around(Point c, double radius, double density) {
    const double mean_gap = 24.0 / std::max(0.1, density * traffic.density);
    for (const auto& ref : map.objects_near(c, radius, scene::Layer::Lane)) {
      const scene::Lane& lane = map.data().lanes[static_cast<size_t>(ref.index)];
      const double len = scene::polyline_length(lane.baseline);
      const double lim = lane.speed_limit.value_or(11.0);
      const bool kerb = kerb_lane(lane);
      for (double s = uniform(3.0, mean_gap); s < len - 8.0; s += 6.0 + std::exponential_distribution<double>(1.0 / mean_gap)(rng)) {
        const Point q = scene::pose_at(lane.baseline, s).point();
        if (scene::distance(q, c) > radius) continue;
        const double u = uniform(0.0, 1.0);
        bool long_vehicle = !(kerb && u < traffic.cyclists) && u < traffic.cyclists + traffic.long_vehicles;
        std::vector<MapId> r{lane.id};
        extend(r, 450.0, long_vehicle);
        long_vehicle = long_vehicle && goes_straight(r);  // where it must turn it is a car
        if (kerb && u < traffic.cyclists) {
          VehicleSpec* v = car(r, s, uniform(3.5, 5.5), 1.8);
          if (v) {
            v->type = scene::ObjectType::Bicycle;
            v->width = 0.7, v->height = 1.7;
            v->desired_speed = uniform(4.0, 6.0);
          }
          continue;
        }
        // Some change lanes on the way (cutting in ahead of whoever is in the other lane,
        // gap accepted): the neighbour lane, then on from there.
        MapId to = 0;
        if (map.roadblock(lane.roadblock_id)->lanes.size() >= 2 && len - s > 70.0 && chance(traffic.lane_changers)) {
          to = neighbour_lane(lane);
          r = {lane.id, to};
          extend(r, 450.0, long_vehicle);
          long_vehicle = long_vehicle && goes_straight(r);
        }
        VehicleSpec* v = car(r, s, lim * uniform(0.5, 0.9), long_vehicle ? uniform(10.0, 13.0) : 0.0);
        if (v && to) v->lane_change_after = uniform(0.0, 12.0);
      }
    }
  }
  void parked_cars(Point c, double radius) {
    for (const auto& slot : town.parking) {
      if (scene::distance(slot.pose.point(), c) > radius || !chance(traffic.parking_occupancy)) continue;
      const double len = uniform(4.2, 5.0);
      const auto b = scene::box_corners(slot.pose, len, 1.9);
      if (!free_at(b, 0.3)) continue;
      fixed(slot.pose, scene::ObjectType::Vehicle, len, uniform(1.8, 2.0), uniform(1.4, 1.8));
    }
    for (const auto& cp : map.data().carparks) {
      if (scene::distance(cp.polygon.front(), c) > radius) continue;
      const Point a = cp.polygon[0], b = cp.polygon[1], d = cp.polygon[3];
      for (double u = 0.08; u < 0.95; u += 0.12)
        if (chance(0.6)) {
          const Point q = a + u * (b - a) + 0.3 * (d - a);
          fixed({q.x, q.y, std::atan2(d.y - a.y, d.x - a.x)}, scene::ObjectType::Vehicle, 4.6, 1.9, 1.5);
        }
    }
  }
  // Pedestrians: walking the sidewalks, waiting at kerbs and crossing, a few jaywalking.
  void people(Point c, double radius) {
    const double T = plan.world.duration_s;
    std::vector<const RoadInfo*> roads;
    for (const auto& r : town.roads)
      if (scene::distance_to_polyline(r.ref, c) < radius) roads.push_back(&r);
    if (roads.empty()) return;
    const int walkers = static_cast<int>(std::lround(traffic.pedestrians * uniform(0.6, 1.4)));
    for (int i = 0; i < walkers; ++i) {
      const RoadInfo& r = *pick(roads);
      const double len = scene::polyline_length(r.ref);
      const bool left = chance(0.5);
      const double side = left ? road_extent_left(r, town.lane_width) + 2.0 : -(road_extent_right(r, town.lane_width) + 2.0);  // mid-sidewalk
      const scene::Polyline walk = scene::offset_polyline(r.ref, side + uniform(-0.8, 0.8));
      const double speed = uniform(0.9, 1.6), s0 = uniform(0.0, len);
      const double dir = chance(0.5) ? 1.0 : -1.0;
      std::vector<double> times;
      std::vector<Point> pts;
      const double pause_at = uniform(0.0, T), pause = chance(0.3) ? uniform(3.0, 15.0) : 0.0;
      double s = s0, tt = 0.0;
      while (tt <= T + 1.0) {
        times.push_back(tt);
        pts.push_back(scene::pose_at(walk, std::clamp(s, 0.0, len)).point());
        if (pause > 0.0 && tt <= pause_at && tt + 2.0 > pause_at) {
          tt += pause;
          times.push_back(tt);
          pts.push_back(pts.back());
        }
        tt += 2.0;
        s += dir * speed * 2.0;
      }
      pedestrian(times, pts);
    }
    // Crossers: wait at the kerb of a crosswalk, then cross (at signals, while its road's
    // traffic is held at red).
    const int crossers = static_cast<int>(std::lround(traffic.pedestrians * 0.5 * uniform(0.5, 1.5)));
    std::vector<MapId> cws;
    for (const auto& ref : map.objects_near(c, radius, scene::Layer::Crosswalk)) cws.push_back(map.id_of(ref));
    for (int i = 0; i < crossers && !cws.empty(); ++i) crossing(pick(cws), uniform(0.0, T - 10.0), uniform(1.1, 1.6));
    // Jaywalkers: straight across a road away from any crosswalk.
    for (int i = 0; i < traffic.jaywalkers; ++i) {
      const RoadInfo& r = *pick(roads);
      const double len = scene::polyline_length(r.ref);
      if (len < 60.0) continue;
      const Pose p = scene::pose_at(r.ref, uniform(25.0, len - 25.0));
      if (!map.objects_near(p.point(), 12.0, scene::Layer::Crosswalk).empty()) continue;
      const double half = (r.lanes_fwd + r.lanes_bwd) * town.lane_width * 0.5 + 5.0;
      const Point a = scene::to_global(p, {0.0, half}), b = scene::to_global(p, {0.0, -half});
      const double t0 = uniform(0.0, T - 15.0), speed = uniform(1.3, 1.9);
      pedestrian({t0, t0 + 2.0 * half / speed}, chance(0.5) ? std::vector<Point>{a, b} : std::vector<Point>{b, a});
    }
  }
  // One crossing of crosswalk `id`: kerb to kerb across its short side, starting at t_step
  // (held back at a signal until the crossed road's approaches are red long enough).
  void crossing(MapId id, double t_step, double speed, bool held_at_signal = true) {
    const scene::Polygon* poly = nullptr;
    for (const auto& cw : map.data().crosswalks)
      if (cw.id == id) poly = &cw.polygon;
    if (!poly || poly->size() != 4) return;
    const scene::Polygon& q = *poly;
    // The long sides are the kerb-to-kerb direction.
    const bool first_long = scene::distance(q[0], q[1]) > scene::distance(q[1], q[2]);
    const Point a = first_long ? 0.5 * (q[0] + q[3]) : 0.5 * (q[0] + q[1]);
    const Point b = first_long ? 0.5 * (q[1] + q[2]) : 0.5 * (q[2] + q[3]);
    const Point u = (1.0 / std::max(scene::distance(a, b), 1e-6)) * (b - a);
    const bool from_a = chance(0.5);
    const Point from = from_a ? a - 1.5 * u : b + 1.5 * u, to = from_a ? b + 1.5 * u : a - 1.5 * u;
    const double dur = scene::distance(from, to) / speed;
    // Held at a signal: no connector whose path crosses it may be green or yellow meanwhile.
    std::vector<MapId> crossing_conns;
    for (const auto& [cid, ivs] : plan.world.lights) {
      const auto* c = map.lane_connector(cid);
      if (c && scene::distance_to_polygon(q, c->baseline.front()) < 6.0) crossing_conns.push_back(cid);
    }
    double t = t_step;
    for (int guard = 0; guard < 200 && held_at_signal && !crossing_conns.empty(); ++guard, t += 0.5) {
      bool red = true;
      for (double tt = t; tt < t + dur + 1.0 && red; tt += 0.5)
        for (MapId cid : crossing_conns) red &= light_at(plan.world, cid, tt) == scene::LightStatus::Red;
      if (red) break;
    }
    const Point wait = from + uniform(-0.6, 0.6) * Point{-u.y, u.x};
    pedestrian({0.0, t, t + dur}, {wait, from, to});
  }
  // An obstruction at arc s of kerb lane `lane` that sticks `into` metres into the lane
  // from its kerb edge: a double-parked car or van (it does not move), or a short work
  // zone (a barrier across the closed strip and a line of cones along it). Returns
  // whether it was placed (the spot may be taken).
  bool obstruction(const scene::Lane& lane, double s, double into) {
    if (bend_curvature(lane.baseline, s - 8.0, s + 22.0) > kNoParkingCurvature) return false;  // not on a bend
    const double half_lane = 0.5 * town.lane_width;
    const Pose p = scene::pose_at(lane.baseline, s);
    if (chance(0.65)) {
      const bool van = chance(0.3);
      const double len = van ? uniform(5.5, 6.6) : uniform(4.4, 5.1), wid = van ? uniform(2.0, 2.2) : uniform(1.8, 2.0);
      const Point q = scene::to_global(p, {0.0, -half_lane + into - 0.5 * wid});
      const Pose at{q.x, q.y, p.heading};
      if (!free_at(scene::box_corners(at, len, wid), 1.5)) return false;
      fixed(at, scene::ObjectType::Vehicle, len, wid, van ? 2.4 : uniform(1.4, 1.8));
      return true;
    }
    const double zone = uniform(8.0, 14.0), len = scene::polyline_length(lane.baseline);
    if (s + zone > len - 5.0) return false;
    const Point mid = scene::to_global(scene::pose_at(lane.baseline, s + 0.5 * zone), {0.0, -half_lane + 0.5 * into});
    if (!free_at(scene::box_corners({mid.x, mid.y, p.heading}, zone, into), 1.5)) return false;
    const double bar = std::max(into, 0.8);
    const Point qb = scene::to_global(p, {0.0, -half_lane + into - 0.5 * bar});
    fixed({qb.x, qb.y, scene::wrap_angle(p.heading + 0.5 * std::numbers::pi)}, scene::ObjectType::Barrier, bar, 0.5, 1.0);
    for (double u = 2.5; u <= zone; u += uniform(2.5, 3.2)) {
      const Pose pk = scene::pose_at(lane.baseline, s + u);
      const Point q = scene::to_global(pk, {0.0, -half_lane + into - 0.2});
      fixed({q.x, q.y, pk.heading}, scene::ObjectType::TrafficCone, 0.4, 0.4, 0.7);
    }
    return true;
  }
  // How far an obstruction sticks into the lane: enough that a car keeping to the lane's
  // middle hits it, little enough that the expert passes it by a nudge (world.h).
  double protrusion() {
    const double least = least_blocking_protrusion(town.lane_width);
    return uniform(least, std::max(least + 0.05, std::min(1.7, most_passable_protrusion(town.lane_width))));
  }
  // The expert may change lanes to pass an obstruction or a cyclist on its route (false
  // where a lead in its lane is what the type is about).
  bool expert_passes = true;
  // The ego's route with a lane change from route[k] (a kerb lane) to its left neighbour,
  // carried on through the same roadblocks by connectors of the same turn, and back into
  // the route's own lane in the first roadblock where the neighbour has no such way on.
  // nullopt where there is no neighbour, the route changes lanes after k, or the
  // neighbour has no way on out of this roadblock.
  std::optional<std::vector<MapId>> pass_on_the_left(const std::vector<MapId>& route, size_t k) const {
    const scene::Lane* lane = map.lane(route[k]);
    if (!lane || lane->lane_index == 0) return std::nullopt;
    for (size_t i = k + 1; i < route.size(); ++i)
      if ((map.lane_connector(route[i]) != nullptr) != ((i - k) % 2 == 1)) return std::nullopt;
    MapId cur = map.roadblock(lane->roadblock_id)->lanes[static_cast<size_t>(lane->lane_index - 1)];
    std::vector<MapId> out(route.begin(), route.begin() + static_cast<long>(k) + 1);
    out.push_back(cur);
    for (size_t i = k + 1; i + 1 < route.size(); i += 2) {
      const ConnectorInfo* want = town.connector(route[i]);
      const MapId next_rb = map.lane(route[i + 1])->roadblock_id;
      MapId found = 0;
      for (MapId c : map.lane(cur)->outgoing) {
        const ConnectorInfo* ci = town.connector(c);
        if (!found && ci && want && ci->turn == want->turn && map.lane(map.lane_connector(c)->to_lane)->roadblock_id == next_rb) found = c;
      }
      if (!found) {
        if (i == k + 1) return std::nullopt;  // it would have to change back before the obstruction
        out.push_back(route[i - 1]);
        out.insert(out.end(), route.begin() + static_cast<long>(i), route.end());
        return out;
      }
      const MapId to = map.lane_connector(found)->to_lane;
      out.push_back(found), out.push_back(to);
      if (to == route[i + 1]) {
        out.insert(out.end(), route.begin() + static_cast<long>(i) + 2, route.end());
        return out;
      }
      cur = to;
    }
    return out;
  }
  // Obstructions on the kerb lanes of the ego's route ahead, about traffic.obstructions
  // per km of it over 400 m (none within the stopping distance of the start), and a few
  // on kerb lanes nearby. On a road of two or more lanes the expert plans a lane change
  // around the first one 70 % of the time (where expert_passes); the world makes it
  // when the gap comes, and it nudges past where none does.
  void obstructions(VehicleSpec& e, Point c, double radius) {
    const double mean_gap = 1000.0 / std::max(traffic.obstructions, 1e-3);
    double start = 0.0, next = e.s0 + 15.0 + e.v0 * e.v0 / 2.0 + std::exponential_distribution<double>(1.0 / mean_gap)(rng);
    const std::vector<MapId> route = e.route;
    bool passing = false;
    for (size_t k = 0; k < route.size(); ++k) {
      const double len = lane_length(map, route[k]);
      const scene::Lane* lane = map.lane(route[k]);
      while (next < start + len && next < e.s0 + 400.0) {
        const double s = next - start;
        if (lane && kerb_lane(*lane) && s > 15.0 && s < len - 20.0) {
          if (obstruction(*lane, s, protrusion()) && expert_passes && !passing && chance(0.7))
            if (auto alt = pass_on_the_left(route, k)) e.route = std::move(*alt), passing = e.lane_change_passes = true;
        }
        next += std::max(30.0, std::exponential_distribution<double>(1.0 / mean_gap)(rng));
      }
      start += len;
      if (start > e.s0 + 400.0) break;
    }
    for (int i = 0; i < traffic.obstacles; ++i) {
      const auto near = map.objects_near(c, radius, scene::Layer::Lane);
      if (near.empty()) return;
      const scene::Lane& lane = map.data().lanes[static_cast<size_t>(pick(near).index)];
      const double len = scene::polyline_length(lane.baseline);
      if (!kerb_lane(lane) || len < 60.0) continue;
      obstruction(lane, uniform(20.0, len - 25.0), protrusion());
    }
  }
  // A slow vehicle ahead on a kerb lane of the ego's route (within 300 m: a cyclist, or a
  // vehicle that wants under 75 % of the ego's speed) is overtaken the same way, 70 % of
  // the time, where no pass is planned yet; the world makes the change once the ego has
  // come up behind it (world.cpp, try_lane_change).
  void overtake_slow_vehicle() {
    VehicleSpec& e = plan.world.vehicles.front();  // re-read: placing traffic grew the vector
    if (!expert_passes || e.lane_change_passes) return;
    double start = 0.0;
    for (size_t k = 0; k < e.route.size() && start < e.s0 + 300.0; start += lane_length(map, e.route[k]), ++k) {
      const scene::Lane* lane = map.lane(e.route[k]);
      if (!lane || !kerb_lane(*lane)) continue;
      for (const VehicleSpec& v : plan.world.vehicles) {
        const bool slow = v.type == scene::ObjectType::Bicycle || v.desired_speed < 0.75 * e.desired_speed;
        if (!v.is_ego && slow && v.route.front() == e.route[k] && (k > 0 || v.s0 > e.s0 + 5.0)) {
          if (chance(0.7))
            if (auto alt = pass_on_the_left(e.route, k)) e.route = std::move(*alt), e.lane_change_passes = true;
          return;
        }
      }
    }
  }
  // Everything around the ego's first few hundred metres.
  void city(double density = 1.0, bool obstacles_on = true) {
    VehicleSpec& e = plan.world.vehicles.front();
    const scene::Path p(map, {e.route.front()});
    const Point c = p.pose(std::min(e.s0, p.length())).point();
    signals(c, 450.0);
    parked_cars(c, 130.0);
    if (obstacles_on) obstructions(e, c, 130.0);
    traffic_around(c, 130.0, density);
    overtake_slow_vehicle();
    people(c, 90.0);
  }
};

// Connectors of a kind anywhere in the town.
std::vector<MapId> connectors_where(const Town& town, const scene::Map& map, const std::function<bool(const scene::LaneConnector&, const ConnectorInfo&)>& f) {
  std::vector<MapId> out;
  for (const auto& c : map.data().lane_connectors) {
    const auto it = town.connectors.find(c.id);
    if (it != town.connectors.end() && f(c, it->second)) out.push_back(c.id);
  }
  std::sort(out.begin(), out.end());
  return out;
}

// What a type's setup works with: the builder and the ways of choosing the place.
struct Placement {
  Builder& b;
  const scene::Map& map;
  const Town& town;
  const std::string& type;

  MapId lane_with(const std::function<bool(const scene::Lane&)>& f) {
    std::vector<MapId> out;
    for (const auto& l : map.data().lanes)
      if (f(l)) out.push_back(l.id);
    if (out.empty()) throw std::invalid_argument("synth: the town has no lane for '" + type + "'");
    return b.pick(out);
  }
  MapId focus(const std::function<bool(const scene::LaneConnector&, const ConnectorInfo&)>& f) {
    const auto v = connectors_where(town, map, f);
    if (v.empty()) throw std::invalid_argument("synth: the town has no junction for '" + type + "'");
    return b.pick(v);
  }
  std::size_t lanes_in_rb(MapId lane) const { return map.roadblock(map.lane(lane)->roadblock_id)->lanes.size(); }
  // The ego `t_arrive` seconds (at speed v) before the focus; the city around it.
  VehicleSpec& ego_to(MapId element, double v, double t_arrive) {
    const auto [route, s0] = b.route_to(element, std::max(15.0, v * t_arrive));
    return b.ego(route, s0, v);
  }
};

const double kFront = scene::kPacifica.front_length;

// ---------------------------------------------------------------- each type's setup

void place_starting_turn(Placement& pl) {
  Builder& b = pl.b;
  const scene::Map& map = pl.map;
  const Turn want = pl.type == "starting_left_turn" ? Turn::Left : Turn::Right;
  const MapId c = pl.focus([&](const scene::LaneConnector&, const ConnectorInfo& i) { return i.turn == want; });
  const double t_arrive = b.uniform(7.0, 13.0);
  pl.ego_to(c, b.uniform(6.0, 10.0), t_arrive);
  // At a signal, its green comes up some time before or just after the ego arrives:
  // it drives through, or waits at the red and starts on the green.
  if (map.lane_connector(c)->has_traffic_light()) b.signal_timed(c, t_arrive + b.uniform(-10.0, 4.0), true);
  b.city();
}

void place_starting_straight_traffic_light_intersection_traversal(Placement& pl) {
  Builder& b = pl.b;
  const MapId c = pl.focus([&](const scene::LaneConnector& lc, const ConnectorInfo& i) { return i.turn == Turn::Straight && lc.has_traffic_light(); });
  const double t_arrive = b.uniform(7.0, 13.0);
  pl.ego_to(c, b.uniform(7.0, 11.0), t_arrive);
  b.signal_timed(c, t_arrive + b.uniform(-10.0, 4.0), true);
  b.city();
}

void place_stopping_with_lead(Placement& pl) {
  Builder& b = pl.b;
  const MapId c = pl.focus([&](const scene::LaneConnector& lc, const ConnectorInfo& i) { return i.turn == Turn::Straight && lc.has_traffic_light(); });
  const double v = b.uniform(7.0, 10.0), t_arrive = b.uniform(8.0, 13.0);
  auto& e = pl.ego_to(c, v, t_arrive);
  // The light goes yellow a few seconds before the lead reaches it: both stop.
  b.signal_timed(c, t_arrive - b.uniform(4.5, 6.5), false);
  const double lead_s = e.s0 + kFront + b.uniform(12.0, 22.0);
  b.car_ahead(e.route, lead_s + 2.5, v);
  b.expert_passes = false;  // the lead in its lane is the point
  b.city();
}

void place_high_lateral_acceleration(Placement& pl) {
  Builder& b = pl.b;
  const scene::Map& map = pl.map;
  // A bend taken near the comfortable lateral limit: curvature k with v_lim^2 k in [1.7, 3].
  // The sharpest point of a lane on a 2 m resampling: (curvature, arc).
  auto sharpest = [](const scene::Lane& l) {
    const scene::CurvaturePeak p = scene::peak_curvature(scene::resample(l.baseline, 2.0));
    return std::pair<double, double>{p.curvature, 2.0 * static_cast<double>(p.vertex)};
  };
  const MapId lane = pl.lane_with([&](const scene::Lane& l) {
    if (!l.speed_limit || scene::polyline_length(l.baseline) < 60.0) return false;
    const double v = *l.speed_limit;
    return v * v * sharpest(l).first > 1.8;  // the expert takes it at min(limit, sqrt(2.3 / k))
  });
  auto [route, s0] = b.route_to(lane, b.uniform(90.0, 150.0) - sharpest(*map.lane(lane)).second);
  b.ego(route, s0, b.uniform(8.0, 11.0)).desired_speed = 40.0;  // as fast as the bend allows
  b.city(0.7);
}

void place_high_magnitude_speed(Placement& pl) {
  Builder& b = pl.b;
  const MapId lane = pl.lane_with([&](const scene::Lane& l) { return l.speed_limit && *l.speed_limit > 13.0 && scene::polyline_length(l.baseline) > 120.0; });
  auto [route, s0] = b.route_to(lane, b.uniform(-20.0, 10.0) + 30.0);
  b.ego(route, s0, b.uniform(3.0, 7.0));  // it gets up to speed inside the window
  b.city(0.7);
}

void place_low_magnitude_speed(Placement& pl) {
  Builder& b = pl.b;
  // A crawling vehicle ahead (a road sweeper, a car looking for parking).
  const MapId lane = pl.lane_with([&](const scene::Lane& l) { return scene::polyline_length(l.baseline) > 130.0; });
  auto [route, s0] = b.route_to(lane, b.uniform(10.0, 40.0));
  auto& e = b.ego(route, s0, b.uniform(3.0, 6.0));
  auto* slow = b.car_ahead(route, s0 + kFront + b.uniform(25.0, 40.0), 0.8, 6.5);
  if (slow) slow->desired_speed = b.uniform(0.7, 1.0), slow->width = 2.3;
  (void)e;
  b.expert_passes = false;  // the lead in its lane is the point
  b.city(0.7);
}

void place_traversing_pickup_dropoff(Placement& pl) {
  Builder& b = pl.b;
  const scene::Map& map = pl.map;
  if (map.data().pudo.empty()) throw std::invalid_argument("synth: the town has no pick-up/drop-off area");
  const auto& pu = b.pick(map.data().pudo);
  Point centre{0, 0};
  for (const Point& q : pu.polygon) centre = centre + (1.0 / static_cast<double>(pu.polygon.size())) * q;
  // The lane whose centreline runs through the area.
  const scene::Lane* l = nullptr;
  double arc = 0.0;
  for (const auto& ref : map.objects_near(centre, 12.0, scene::Layer::Lane)) {
    const scene::Lane& cand = map.data().lanes[static_cast<size_t>(ref.index)];
    const auto pr = scene::project(cand.baseline, centre);
    if (scene::contains(pu.polygon, scene::pose_at(cand.baseline, pr.arc).point())) l = &cand, arc = pr.arc;
  }
  if (!l) throw std::invalid_argument("synth: pick-up area off the lanes");
  auto [route, s0] = b.route_to(l->id, b.uniform(75.0, 130.0) - arc);
  b.ego(route, s0, b.uniform(5.0, 8.0));
  // Most of the time someone is being picked up: a car stopped in the area, half in the lane.
  if (const double len = scene::polyline_length(l->baseline); b.chance(0.85) && len > 40.0)
    b.obstruction(*l, std::clamp(arc + b.uniform(-4.0, 10.0), 16.0, len - 21.0), b.protrusion());
  b.city(0.8);
}

void place_waiting_for_pedestrian_to_cross(Placement& pl) {
  Builder& b = pl.b;
  const scene::Map& map = pl.map;
  // A crosswalk on the route; someone steps off the kerb as the ego comes up to it.
  const MapId c = pl.focus([&](const scene::LaneConnector&, const ConnectorInfo& i) { return i.turn != Turn::Left; });
  const double v = b.uniform(6.0, 9.0), t_arrive = b.uniform(8.0, 12.0);
  auto& e = pl.ego_to(c, v, t_arrive);
  // Nobody placed between the ego and the junction: it comes up to the crosswalk first in line.
  {
    const scene::Path approach(map, std::vector<MapId>(e.route.begin(), std::find(e.route.begin(), e.route.end(), c)));
    for (double s = e.s0; s < approach.length(); s += 4.0) {
      const Pose q = approach.pose(s);
      b.occupied.push_back(scene::box_corners({q.x, q.y, q.heading}, 6.0, 2.5));
    }
  }
  b.city(0.8);
  // The crosswalk the ego's path runs over: at the end of its approach lane, else in
  // the junction.
  const scene::LaneConnector& lc = *map.lane_connector(c);
  const scene::Polyline& approach = map.lane(lc.from_lane)->baseline;
  const double approach_len = scene::polyline_length(approach);
  std::vector<Point> path_points;
  for (double u = 0.0; u <= 15.0; u += 0.5) path_points.push_back(scene::pose_at(approach, std::max(0.0, approach_len - u)).point());
  for (double u = 0.0; u <= scene::polyline_length(lc.baseline); u += 0.5) path_points.push_back(scene::pose_at(lc.baseline, u).point());
  MapId best = 0;
  for (const Point& q : path_points) {
    for (const auto& ref : map.objects_at(q, scene::Layer::Crosswalk)) best = map.id_of(ref);
    if (best) break;
  }
  if (!best) throw std::invalid_argument("synth: no crosswalk at that approach");
  // Someone waiting at the kerb steps out as the ego comes up (whenever that is: the
  // ego may be held up on the way), 1-2.5 s after it is within 18-30 m.
  b.crossing(best, b.uniform(1.0, 2.5), b.uniform(1.0, 1.3), false);
  b.plan.world.pedestrians.back().start_when_ego_within = b.uniform(18.0, 30.0);
}

void place_behind_long_vehicle(Placement& pl) {
  Builder& b = pl.b;
  const MapId lane = pl.lane_with([&](const scene::Lane& l) { return scene::polyline_length(l.baseline) > 110.0; });
  auto [route, s0] = b.route_to(lane, b.uniform(10.0, 30.0));
  const double v = b.uniform(5.0, 8.0);
  auto& e = b.ego(route, s0, v + b.uniform(0.0, 2.0));
  e.style.headway = b.uniform(0.8, 1.1);
  const double bus_len = b.uniform(11.0, 13.5);
  auto* bus = b.car_ahead(route, s0 + kFront + b.uniform(14.0, 28.0) + 0.5 * bus_len, v, bus_len);
  if (bus) bus->desired_speed = v, bus->width = 2.55, bus->height = 3.2;
  b.expert_passes = false;  // the lead in its lane is the point
  b.city(0.8);
}

void place_stationary_in_traffic(Placement& pl) {
  Builder& b = pl.b;
  const scene::Map& map = pl.map;
  // A queue at a red light on a wide approach; the ego joins it.
  const MapId c = pl.focus([&](const scene::LaneConnector& lc, const ConnectorInfo& i) {
    return i.turn == Turn::Straight && lc.has_traffic_light() && pl.lanes_in_rb(lc.from_lane) >= 2 && lane_length(map, lc.from_lane) > 90.0;
  });
  const double t_green = b.uniform(16.0, 24.0);
  b.signal_timed(c, t_green, true);
  const scene::LaneConnector& lc = *map.lane_connector(c);
  const auto& lanes = map.roadblock(map.lane(lc.from_lane)->roadblock_id)->lanes;
  const double v = b.uniform(5.0, 8.0);
  const double queue_len = b.uniform(25.0, 45.0);
  auto [route, s0] = b.route_to(c, queue_len + v * b.uniform(4.0, 7.0) + 12.0);
  b.ego(route, s0, v);
  for (MapId l : lanes) {
    const double len = lane_length(map, l);
    std::vector<MapId> r{l};
    b.extend(r, 600.0);
    for (double x = len - 4.5 - 0.3 - 2.6; x > len - 4.5 - queue_len - (l == lc.from_lane ? 0.0 : 12.0); x -= b.uniform(6.8, 7.6))
      b.car(r, x, 0.0, 4.6);
  }
  b.city(1.3, false);
}

void place_near_multiple_vehicles(Placement& pl) {
  Builder& b = pl.b;
  const scene::Map& map = pl.map;
  // Dense moving traffic on a wide road, all lanes both ways.
  const bool three = std::any_of(map.data().lanes.begin(), map.data().lanes.end(), [&](const scene::Lane& l) {
    return scene::polyline_length(l.baseline) > 140.0 && map.roadblock(l.roadblock_id)->lanes.size() >= 3;
  });
  const MapId lane = pl.lane_with([&](const scene::Lane& l) {
    return scene::polyline_length(l.baseline) > 140.0 && map.roadblock(l.roadblock_id)->lanes.size() >= (three ? 3u : 2u) && l.lane_index == 1;
  });
  auto [route, s0] = b.route_to(lane, -b.uniform(5.0, 25.0));  // on the wide road already
  const double v = std::min(b.uniform(8.0, 10.0), b.limit_at(lane));
  auto& e = b.ego(route, s0, v);
  e.style.headway = 0.6, e.style.min_gap = 1.8;
  for (MapId id : e.route)  // the platoon keeps moving: green ahead
    if (map.lane_connector(id)) {
      b.signal_timed(id, 0.0, true);
      break;
    }
  const Point at = scene::pose_at(*map.baseline(route.front()), s0).point();
  for (const auto& ref : map.objects_near(at, 60.0, scene::Layer::Lane)) {
    const scene::Lane& l = map.data().lanes[static_cast<size_t>(ref.index)];
    const double len = scene::polyline_length(l.baseline);
    std::vector<MapId> r{l.id};
    b.extend(r, 600.0);
    for (double x = b.uniform(3.0, 8.0); x < len - 10.0; x += b.uniform(8.8, 10.5)) {
      auto* c = b.car(r, x, v, 4.7);
      if (c) c->style.headway = 0.5, c->style.min_gap = 1.5, c->desired_speed = v * 1.15;
    }
  }
  b.city(0.8, false);
}

void place_changing_lane(Placement& pl) {
  Builder& b = pl.b;
  const scene::Map& map = pl.map;
  // A lane change onto a lane with traffic: the ego waits for a gap.
  const MapId lane = pl.lane_with([&](const scene::Lane& l) {
    return scene::polyline_length(l.baseline) > 150.0 && map.roadblock(l.roadblock_id)->lanes.size() >= 2;
  });
  const MapId to = b.neighbour_lane(*map.lane(lane));
  auto [route, s0] = b.route_to(lane, b.uniform(5.0, 25.0), 0.0);
  // Cut at the lane, change to the neighbour, go on from there.
  while (route.back() != lane) route.pop_back();
  route.push_back(to);
  b.extend(route, 700.0);
  auto& e = b.ego(route, s0, b.uniform(7.0, 10.0));
  e.lane_change_after = b.uniform(6.5, 12.0);
  b.city(1.0, false);
}

void place_following_lane_with_lead(Placement& pl) {
  Builder& b = pl.b;
  const MapId lane = pl.lane_with([&](const scene::Lane& l) { return scene::polyline_length(l.baseline) > 120.0; });
  auto [route, s0] = b.route_to(lane, b.uniform(10.0, 30.0));
  const double v = b.uniform(5.0, 7.5);
  auto& e = b.ego(route, s0, v + b.uniform(2.0, 3.5));
  e.style.headway = b.uniform(0.55, 0.7), e.style.min_gap = 1.5;
  auto* lead = b.car_ahead(route, s0 + kFront + b.uniform(25.0, 40.0) + 2.4, v);  // closed up on within the window
  if (lead) lead->desired_speed = v;
  b.expert_passes = false;  // the lead in its lane is the point
  b.city(0.9);
}

}  // namespace

// ---------------------------------------------------------------- triggers
namespace {

struct EgoView {
  scene::Pose rear;
  scene::Pose center;
  std::array<Point, 4> box;
  double speed, ax, ay, yaw_rate;
};

EgoView ego_view(const scene::Frame& f) {
  EgoView e;
  e.rear = f.ego.rear_axle;
  e.center = scene::center_pose(e.rear);
  e.box = scene::footprint(e.rear);
  e.speed = f.ego.speed(), e.ax = f.ego.ax, e.ay = f.ego.ay, e.yaw_rate = f.ego.yaw_rate;
  return e;
}

struct Lead {
  const scene::TrackedObject* object = nullptr;
  double gap = INFINITY, lateral = 0.0;
};

Lead lead_vehicle(const scene::Frame& f, double max_lateral = 1.5) {
  Lead best;
  for (const auto& o : f.objects) {
    if (o.type != scene::ObjectType::Vehicle) continue;
    const Point q = scene::to_local(f.ego.rear_axle, o.center.point());
    if (q.x <= 0.0 || std::abs(q.y) > max_lateral) continue;
    // Nearest point of its box along the ego heading.
    double back = INFINITY;
    for (const Point& c : o.corners()) back = std::min(back, scene::to_local(f.ego.rear_axle, c).x);
    const double gap = back - scene::kPacifica.front_length;
    if (gap < best.gap) best = {&o, gap, q.y};
  }
  return best;
}

double turn_angle(const scene::LaneConnector& c) {
  const auto& b = c.baseline;
  const double h0 = std::atan2(b[1].y - b[0].y, b[1].x - b[0].x);
  const size_t n = b.size();
  const double h1 = std::atan2(b[n - 1].y - b[n - 2].y, b[n - 1].x - b[n - 2].x);
  return scene::wrap_angle(h1 - h0);
}

enum class TurnKind { Left, Right, StraightSignalised };

bool in_connector_of(const scene::Map& map, Point p, TurnKind kind) {
  for (const auto& ref : map.objects_at(p, scene::Layer::LaneConnector)) {
    const auto& c = map.data().lane_connectors[static_cast<size_t>(ref.index)];
    const double a = turn_angle(c);
    if (kind == TurnKind::Left && a > 0.6) return true;
    if (kind == TurnKind::Right && a < -0.6) return true;
    if (kind == TurnKind::StraightSignalised && std::abs(a) <= 0.6 && c.has_traffic_light()) return true;
  }
  return false;
}

int vehicles_within(const scene::Frame& f, const EgoView& e, double radius, double min_speed) {
  int n = 0;
  for (const auto& o : f.objects)
    if (o.type == scene::ObjectType::Vehicle && o.speed() > min_speed) {
      const auto c = o.corners();
      if (scene::convex_distance(e.box, c) < radius) ++n;
    }
  return n;
}

// The frame a trigger is tested at.
struct TriggerFrame {
  const scene::Map& map;
  const std::vector<scene::Frame>& frames;
  int k;
  const scene::Frame& f;
  const EgoView& e;
};

// ---------------------------------------------------------------- each type's trigger

// A turn starts as the front bumper enters the turn's connector: the log's first frame
// is the tag's, and a replay that starts there has its wheels straight (nuPlan starts
// the ego with steering 0), so the tag comes before the bend does.

bool holds_starting_left_turn(const TriggerFrame& t) {
  const scene::Map& map = t.map;
  const EgoView& e = t.e;
  return e.speed > 0.3 && in_connector_of(map, scene::front_of(e.rear), TurnKind::Left);
}

bool holds_starting_right_turn(const TriggerFrame& t) {
  const scene::Map& map = t.map;
  const EgoView& e = t.e;
  return e.speed > 0.3 && in_connector_of(map, scene::front_of(e.rear), TurnKind::Right);
}

bool holds_starting_straight_traffic_light_intersection_traversal(const TriggerFrame& t) {
  const scene::Map& map = t.map;
  const EgoView& e = t.e;
  return e.speed > 0.3 && in_connector_of(map, e.rear.point(), TurnKind::StraightSignalised);
}

bool holds_stopping_with_lead(const TriggerFrame& t) {
  const scene::Frame& f = t.f;
  const EgoView& e = t.e;
  return e.ax < -0.6 && e.speed < 0.3 && lead_vehicle(f).gap < 6.0;
}

bool holds_high_lateral_acceleration(const TriggerFrame& t) {
  const scene::Map& map = t.map;
  const EgoView& e = t.e;
  return std::abs(e.ay) > 1.5 && std::abs(e.ay) < 3.0 && std::abs(e.yaw_rate) > 0.1 &&
         !map.in_layer(e.rear.point(), scene::Layer::Intersection) && !map.in_layer(e.rear.point(), scene::Layer::LaneConnector);
}

bool holds_high_magnitude_speed(const TriggerFrame& t) {
  const EgoView& e = t.e;
  return e.speed > 9.0 && std::abs(e.ax) < 0.5;
}

bool holds_low_magnitude_speed(const TriggerFrame& t) {
  const EgoView& e = t.e;
  return e.speed > 0.3 && e.speed < 1.2 && std::abs(e.ax) < 0.5;
}

bool holds_traversing_pickup_dropoff(const TriggerFrame& t) {
  const scene::Map& map = t.map;
  const EgoView& e = t.e;
  return e.speed > 0.3 && map.in_layer(e.center.point(), scene::Layer::Pudo);
}

bool holds_waiting_for_pedestrian_to_cross(const TriggerFrame& t) {
  const scene::Map& map = t.map;
  const scene::Frame& f = t.f;
  const EgoView& e = t.e;
  if (e.speed >= 0.3) return false;
  for (const auto& o : f.objects) {
    if (o.type != scene::ObjectType::Pedestrian) continue;
    if (scene::to_local(e.rear, o.center.point()).x <= 0.0) continue;
    if (!map.in_layer(o.center.point(), scene::Layer::Crosswalk)) continue;
    if (scene::distance_to_polygon(e.box, o.center.point()) < 8.0) return true;
  }
  return false;
}

bool holds_behind_long_vehicle(const TriggerFrame& t) {
  const scene::Frame& f = t.f;
  const Lead l = lead_vehicle(f, 0.5);
  return l.object && l.object->length > 8.0 && l.gap >= 3.0 && l.gap <= 10.0;
}

bool holds_stationary_in_traffic(const TriggerFrame& t) {
  const scene::Frame& f = t.f;
  const EgoView& e = t.e;
  return e.speed < 0.1 && vehicles_within(f, e, 8.0, -1.0) > 6;
}

bool holds_near_multiple_vehicles(const TriggerFrame& t) {
  const scene::Frame& f = t.f;
  const EgoView& e = t.e;
  return e.speed > 6.0 && vehicles_within(f, e, 8.0, 0.5) > 6;
}

bool holds_changing_lane(const TriggerFrame& t) {
  const scene::Map& map = t.map;
  const auto& frames = t.frames;
  const int k = t.k;
  const EgoView& e = t.e;
  const scene::Lane* lane = map.lane_at(e.rear.point());
  if (!lane || k + 1 >= static_cast<int>(frames.size())) return false;
  const auto p0 = scene::project(lane->baseline, e.rear.point());
  const auto p1 = scene::project(lane->baseline, frames[static_cast<size_t>(k + 1)].ego.rear_axle.point());
  if (std::abs(p1.lateral - p0.lateral) / 0.05 <= 0.15) return false;
  for (int j = k + 1; j < std::min(static_cast<int>(frames.size()), k + kTriggerLookahead); ++j) {
    const scene::Lane* other = map.lane_at(frames[static_cast<size_t>(j)].ego.rear_axle.point());
    if (other && other->id != lane->id && other->roadblock_id == lane->roadblock_id && std::abs(other->lane_index - lane->lane_index) == 1)
      return true;
  }
  return false;
}

bool holds_following_lane_with_lead(const TriggerFrame& t) {
  const scene::Frame& f = t.f;
  const EgoView& e = t.e;
  const Lead l = lead_vehicle(f, 1.0);
  return e.speed > 3.5 && l.object && l.object->speed() > 3.5 && l.gap < 7.5;
}

// The 14 types, in Val14's order: each one's setup, its trigger, and whether it is
// tagged at the start of its manoeuvre (the trigger holds at k and did not 0.5 s before).
struct ScenarioType {
  const char* name;
  void (*place)(Placement&);
  bool (*holds)(const TriggerFrame&);
  bool starts;
};

constexpr ScenarioType kScenarioTypes[] = {
    {"starting_left_turn", place_starting_turn, holds_starting_left_turn, true},
    {"starting_right_turn", place_starting_turn, holds_starting_right_turn, true},
    {"starting_straight_traffic_light_intersection_traversal", place_starting_straight_traffic_light_intersection_traversal, holds_starting_straight_traffic_light_intersection_traversal, true},
    {"stopping_with_lead", place_stopping_with_lead, holds_stopping_with_lead, false},
    {"high_lateral_acceleration", place_high_lateral_acceleration, holds_high_lateral_acceleration, false},
    {"high_magnitude_speed", place_high_magnitude_speed, holds_high_magnitude_speed, false},
    {"low_magnitude_speed", place_low_magnitude_speed, holds_low_magnitude_speed, false},
    {"traversing_pickup_dropoff", place_traversing_pickup_dropoff, holds_traversing_pickup_dropoff, false},
    {"waiting_for_pedestrian_to_cross", place_waiting_for_pedestrian_to_cross, holds_waiting_for_pedestrian_to_cross, false},
    {"behind_long_vehicle", place_behind_long_vehicle, holds_behind_long_vehicle, false},
    {"stationary_in_traffic", place_stationary_in_traffic, holds_stationary_in_traffic, false},
    {"near_multiple_vehicles", place_near_multiple_vehicles, holds_near_multiple_vehicles, false},
    {"changing_lane", place_changing_lane, holds_changing_lane, true},
    {"following_lane_with_lead", place_following_lane_with_lead, holds_following_lane_with_lead, false},
};

const ScenarioType* find_type(const std::string& name) {
  for (const ScenarioType& t : kScenarioTypes)
    if (name == t.name) return &t;
  return nullptr;
}

bool holds_now(const ScenarioType& type, const scene::Map& map, const std::vector<scene::Frame>& frames, int k) {
  const scene::Frame& f = frames[static_cast<size_t>(k)];
  const EgoView e = ego_view(f);
  return type.holds({map, frames, k, f, e});
}

}  // namespace

ScenarioPlan plan_scenario(const Town& town, const scene::Map& map, const std::string& type, std::mt19937_64& rng,
                           TokenSource& tokens, const TrafficParams& traffic) {
  const ScenarioType* spec = find_type(type);
  if (!spec) throw std::invalid_argument("synth: unknown scenario type '" + type + "' (the 14 Val14 types are generated)");
  Builder b{town, map, rng, tokens, traffic, {}, {}, {}};
  b.plan.type = type;
  b.plan.world.duration_s = 40.0;
  Placement place{b, map, town, type};
  spec->place(place);
  for (const auto& v : b.plan.world.vehicles)
    if (v.is_ego) {
      if (b.route_length(v.route) - v.s0 < 250.0)
        throw std::invalid_argument("synth: the ego's route is too short (the town's edge)");
      b.plan.route_roadblocks = roadblocks_of(map, v.route);
    }
  return b.plan;
}


bool trigger_holds(const std::string& type, const scene::Map& map, const std::vector<scene::Frame>& frames, int k) {
  const ScenarioType* spec = find_type(type);
  if (!spec) throw std::invalid_argument("trigger: unknown scenario type '" + type + "'");
  if (k < 0 || k >= static_cast<int>(frames.size())) return false;
  if (!holds_now(*spec, map, frames, k)) return false;
  if (spec->starts && k >= 10 && holds_now(*spec, map, frames, k - 10)) return false;
  return true;
}

}  // namespace hoplan::synth
