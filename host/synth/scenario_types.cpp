#include "host/synth/scenario_types.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "host/scene/vehicle.h"

namespace hoplan::synth {

using scene::MapId;
using scene::Point;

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

constexpr int W = static_cast<int>(Arm::West), E = static_cast<int>(Arm::East), S = static_cast<int>(Arm::South),
              N = static_cast<int>(Arm::North);

struct Builder {
  const Town& town;
  const scene::Map& map;
  std::mt19937_64& rng;
  TokenSource& tokens;
  ScenarioPlan plan;

  double uniform(double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); }
  int integer(int a, int b) { return std::uniform_int_distribution<int>(a, b)(rng); }

  MapId in_lane(int arm, int i) const { return town.arms[static_cast<size_t>(arm)].inbound_lanes.at(static_cast<size_t>(i)); }
  MapId out_lane(int arm, int i) const { return town.arms[static_cast<size_t>(arm)].outbound_lanes.at(static_cast<size_t>(i)); }
  std::vector<MapId> route(int from_arm, int in_i, int to_arm, int out_i) const {
    const MapId a = in_lane(from_arm, in_i), b = out_lane(to_arm, out_i);
    return extend_straight({a, connector(a, b), b});
  }
  MapId connector(MapId from, MapId to) const {
    const auto it = town.lane_connector.find({from, to});
    if (it == town.lane_connector.end()) throw std::logic_error("synth: no connector between the lanes");
    return it->second;
  }
  // On through further junctions straight ahead, as long as the road goes on.
  std::vector<MapId> extend_straight(std::vector<MapId> r) const {
    for (int guard = 0; guard < 8; ++guard) {
      const scene::Lane* last = map.lane(r.back());
      MapId next = 0;
      for (MapId c : last->outgoing)
        if (town.connector_turn.at(c) == Turn::Straight) next = c;
      if (!next) break;
      r.push_back(next);
      r.push_back(map.lane_connector(next)->to_lane);
    }
    return r;
  }
  double lane_length(MapId lane) const { return scene::polyline_length(map.lane(lane)->baseline); }
  // Arc on a west-arm inbound lane of the local x coordinate.
  double west_arc(double x) const { return x + town.half_x + town.west_length; }
  Point utm(Point local) const { return local + town.origin_utm; }

  VehicleSpec& ego(std::vector<MapId> r, double s_rear, double v, double desired) {
    VehicleSpec e;
    e.token = tokens.next();
    e.is_ego = true;
    e.route = std::move(r);
    e.s0 = s_rear, e.v0 = v, e.desired_speed = desired;
    plan.world.vehicles.push_back(e);
    return plan.world.vehicles.back();
  }
  VehicleSpec& car(std::vector<MapId> r, double s_center, double v, double desired, double length = 0.0) {
    VehicleSpec c;
    c.token = tokens.next();
    c.route = std::move(r);
    c.length = length > 0.0 ? length : uniform(4.3, 5.2);
    c.width = c.length > 7.0 ? 2.55 : uniform(1.8, 2.05);
    c.height = c.length > 7.0 ? 3.2 : uniform(1.4, 1.9);
    c.s0 = s_center, c.v0 = v, c.desired_speed = desired;
    plan.world.vehicles.push_back(c);
    return plan.world.vehicles.back();
  }
  void pedestrian(std::vector<double> times, std::vector<Point> local_points) {
    PedestrianSpec p;
    p.token = tokens.next();
    p.times = std::move(times);
    for (const Point& q : local_points) p.points.push_back(utm(q));
    plan.world.pedestrians.push_back(std::move(p));
  }
  void parked(Point local, double heading, scene::ObjectType type = scene::ObjectType::Vehicle) {
    StaticSpec s;
    s.token = tokens.next();
    s.type = type;
    const Point p = utm(local);
    s.pose = {p.x, p.y, heading};
    if (type == scene::ObjectType::TrafficCone) s.length = s.width = 0.4, s.height = 0.7;
    if (type == scene::ObjectType::GenericObject) s.length = 1.0, s.width = 0.8, s.height = 1.0;
    if (type == scene::ObjectType::Barrier) s.length = 2.0, s.width = 0.5, s.height = 1.0;
    plan.world.statics.push_back(s);
  }
  std::vector<MapId> from_arm(int arm) const {
    std::vector<MapId> out;
    for (const auto& [id, a] : town.connector_from_arm)
      if (static_cast<int>(a) == arm) out.push_back(id);
    return out;
  }
  void green(double t0, double t1, std::initializer_list<int> arms) {
    LightPhase p{t0, t1, {}};
    for (int a : arms)
      for (MapId id : from_arm(a)) p.green.push_back(id);
    plan.world.phases.push_back(std::move(p));
  }

  // Life around the scenario: opposite-direction traffic (one long vehicle, one lane
  // change), a cyclist, parked cars in the car park, pedestrians on the sidewalks.
  void background(bool opposite_traffic = true) {
    const double w = town.lane_width;
    if (opposite_traffic) {
      const int n = integer(2, 4);
      for (int i = 0; i < n; ++i) {
        const int lane = integer(0, 2);
        auto& c = car(route(E, lane, W, lane), uniform(20.0, 260.0), uniform(7.0, 10.0), uniform(8.0, 11.0), i == 0 ? 11.0 : 0.0);
        if (i == 1 && lane < 2) {  // changes into the lane to its right
          c.route = route(E, lane + 1, W, lane + 1);
          c.initial_lateral = w;
          c.lane_change_start = uniform(3.0, 12.0);
        }
      }
    }
    // The unsignalised junction up the north arm: minor-road cars stopping at their
    // stop signs, a southbound car on the priority road through it.
    {
      const auto& mw = town.minor_west;
      const auto& me = town.minor_east;
      const double len_w = lane_length(mw.inbound_lanes[0]);
      car(extend_straight({mw.inbound_lanes[0], connector(mw.inbound_lanes[0], me.outbound_lanes[0]), me.outbound_lanes[0]}),
          len_w - uniform(40.0, 90.0), 8.0, 10.0);
      const double len_e = lane_length(me.inbound_lanes[0]);
      car(extend_straight({me.inbound_lanes[0], connector(me.inbound_lanes[0], mw.outbound_lanes[0]), mw.outbound_lanes[0]}),
          len_e - uniform(60.0, 120.0), 8.0, 10.0);
      const auto& nb = town.north_beyond;
      const int lane = integer(0, 1);
      const MapId into_a = town.arms[static_cast<size_t>(N)].inbound_lanes[static_cast<size_t>(lane)];
      std::vector<MapId> r{nb.inbound_lanes[static_cast<size_t>(lane)], connector(nb.inbound_lanes[static_cast<size_t>(lane)], into_a), into_a};
      r.push_back(connector(into_a, out_lane(S, lane)));
      r.push_back(out_lane(S, lane));
      car(std::move(r), uniform(150.0, 300.0), 9.0, 10.0);
    }
    // A cyclist westbound near the kerb.
    {
      auto& b = car(route(E, 2, W, 2), uniform(120.0, 200.0), 4.5, 4.5);
      b.type = scene::ObjectType::Bicycle;
      b.length = 1.8, b.width = 0.7, b.height = 1.7;
    }
    for (int i = 0; i < integer(2, 5); ++i)
      parked({-240.0 + 6.0 * i, -3 * w - 10.0 - 10.0 * (i % 2)}, 0.5 * 3.14159265358979 + 0.02 * i);
    // Cones and a barrier closing off part of the car park.
    for (int i = 0; i < 3; ++i) parked({-200.0 - 1.5 * i, -3 * w - 6.0}, 0.0, scene::ObjectType::TrafficCone);
    parked({-205.0, -3 * w - 8.0}, 0.0, scene::ObjectType::Barrier);
    // Pedestrians strolling along the north sidewalk of the west arm.
    for (int i = 0; i < integer(1, 3); ++i) {
      const double x0 = uniform(-250.0, -120.0), y = 3 * w + 2.5 + uniform(0.0, 1.5), speed = uniform(1.0, 1.5);
      const double dir = i % 2 ? 1.0 : -1.0;
      pedestrian({0.0, 40.0}, {{x0, y}, {x0 + dir * speed * 40.0, y}});
    }
  }
};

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

}  // namespace

ScenarioPlan plan_scenario(const Town& town, const scene::Map& map, const std::string& type, std::mt19937_64& rng,
                           TokenSource& tokens) {
  Builder b{town, map, rng, tokens, {}};
  b.plan.type = type;
  const double w = town.lane_width;
  const double stop_x = -town.half_x - 4.5;  // where a front bumper waits at the west stop line
  const double limit = town.main_speed_limit;
  const double front = scene::kPacifica.front_length;

  if (type == "starting_left_turn") {
    b.green(0.0, 60.0, {W});  // protected left: the west approach alone
    b.ego(b.route(W, 0, N, 0), b.west_arc(stop_x - b.uniform(70.0, 95.0)), 8.0, limit);
    b.car(b.route(W, 1, E, 1), b.west_arc(stop_x - b.uniform(20.0, 40.0)), 9.0, 10.0);
    b.background(false);
  } else if (type == "starting_right_turn") {
    b.green(0.0, 60.0, {W, E});
    b.ego(b.route(W, 2, S, 1), b.west_arc(stop_x - b.uniform(60.0, 85.0)), 7.0, limit);
    b.car(b.route(W, 1, E, 1), b.west_arc(stop_x - b.uniform(30.0, 60.0)), 9.0, 10.0);
    b.background();
  } else if (type == "starting_straight_traffic_light_intersection_traversal") {
    b.green(0.0, 60.0, {W, E});
    const int lane = b.integer(0, 2);
    b.ego(b.route(W, lane, E, lane), b.west_arc(stop_x - b.uniform(80.0, 110.0)), 9.0, limit);
    // Cross traffic waiting at its red light.
    b.car(b.route(N, 0, S, 0), b.uniform(100.0, 130.0), 8.0, 10.0);
    b.car(b.route(S, 1, N, 1), b.uniform(100.0, 130.0), 8.0, 10.0);
    b.background();
  } else if (type == "stopping_with_lead") {
    const double t_green = b.uniform(24.0, 28.0);
    b.green(0.0, t_green - 3.0, {N, S});
    b.green(t_green, 60.0, {W, E});
    const int lane = b.integer(0, 2);
    const double lead_x = stop_x - b.uniform(70.0, 100.0);
    b.car(b.route(W, lane, E, lane), b.west_arc(lead_x), 9.0, 10.0);
    b.ego(b.route(W, lane, E, lane), b.west_arc(lead_x - 2.5 - front - 2.0 - 9.0 * 1.2), 9.0, limit);
    b.car(b.route(N, 0, S, 0), b.uniform(60.0, 120.0), 9.0, 10.0);
    b.background();
  } else if (type == "high_lateral_acceleration") {
    b.green(0.0, 60.0, {W, E});
    const int lane = b.integer(0, 2);
    // Reach the bend after about 10 s at ~12 m/s.
    const double bend_x = town.half_x + town.east_straight;
    b.ego(b.route(W, lane, E, lane), b.west_arc(bend_x - b.uniform(105.0, 125.0)), 11.5, limit);
    b.background();
  } else if (type == "high_magnitude_speed") {
    b.green(0.0, 60.0, {W, E});
    const int lane = b.integer(0, 2);
    b.ego(b.route(W, lane, E, lane), b.west_arc(-town.half_x - town.west_length + b.uniform(5.0, 30.0)), b.uniform(10.0, limit - 0.5), limit);
    b.background();
  } else if (type == "low_magnitude_speed") {
    b.green(0.0, 60.0, {W, E});
    // A slow vehicle (a road sweeper) in the right lane ahead; the ego crawls behind it.
    const double lead_x = -town.half_x - town.west_length + b.uniform(60.0, 80.0);
    auto& sweeper = b.car(b.route(W, 2, E, 2), b.west_arc(lead_x), 0.8, 0.8, 6.5);
    sweeper.width = 2.3;
    b.ego(b.route(W, 2, E, 2), b.west_arc(lead_x - 3.25 - front - b.uniform(6.0, 10.0)), 2.0, limit);
    b.background();
  } else if (type == "traversing_pickup_dropoff") {
    b.green(0.0, 60.0, {W, E});
    b.ego(b.route(W, 2, E, 2), b.west_arc(town.pudo_x0 - b.uniform(40.0, 55.0)), 6.0, 7.0);
    b.background();
  } else if (type == "waiting_for_pedestrian_to_cross") {
    b.green(0.0, 60.0, {W, E});
    const int lane = b.integer(1, 2);
    const double cx = town.midblock_crosswalk_x;
    const double ego_x = cx - b.uniform(85.0, 100.0);
    b.ego(b.route(W, lane, E, lane), b.west_arc(ego_x), 8.0, 9.0);
    // Steps off the south kerb when the ego is ~30 m away, crosses at 1.2-1.4 m/s.
    const double t_step = std::max(2.0, (cx - ego_x - 35.0) / 8.0);
    const double speed = b.uniform(1.2, 1.4);
    const double y0 = -3 * w - 2.5, y1 = 3 * w + 2.5;  // sidewalk to sidewalk
    b.pedestrian({0.0, t_step, t_step + (y1 - y0) / speed}, {{cx + b.uniform(-1.0, 1.0), y0}, {cx, y0}, {cx, y1}});
    b.background();
  } else if (type == "behind_long_vehicle") {
    b.green(0.0, 60.0, {W, E});
    const int lane = b.integer(1, 2);
    const double v = b.uniform(5.0, 6.0);
    const double bus_x = -town.half_x - town.west_length + b.uniform(60.0, 90.0);
    auto& bus = b.car(b.route(W, lane, E, lane), b.west_arc(bus_x), v, v, b.uniform(11.0, 13.0));
    const double gap = 2.0 + 1.0 * v;
    auto& e = b.ego(b.route(W, lane, E, lane), b.west_arc(bus_x - 0.5 * bus.length - gap - front), v, limit);
    e.headway = 1.0;
    b.background();
  } else if (type == "stationary_in_traffic") {
    const double t_green = b.uniform(17.0, 20.0);  // the queue moves off near the window's end
    b.green(0.0, t_green - 3.0, {N, S});
    b.green(t_green, 60.0, {W, E});
    // A stopped queue in all three lanes; the ego second in the middle lane.
    const double gap = 2.0 + 0.35;
    for (int lane = 0; lane < 3; ++lane) {
      double x_front = stop_x - 0.35;  // front bumper of the queue's first car
      for (int k = 0; k < 4; ++k) {
        if (lane == 1 && k == 1) {
          b.ego(b.route(W, 1, E, 1), b.west_arc(x_front - front), 0.0, limit);
          x_front -= scene::kPacifica.length() + gap;
          continue;
        }
        const double len = b.uniform(4.4, 5.0);
        b.car(b.route(W, lane, E, lane), b.west_arc(x_front - 0.5 * len), 0.0, 10.0, len);
        x_front -= len + gap;
      }
    }
    b.car(b.route(N, 1, S, 1), b.uniform(60.0, 120.0), 9.0, 10.0);
    b.car(b.route(S, 0, N, 0), b.uniform(60.0, 120.0), 9.0, 10.0);
    b.background();
  } else if (type == "near_multiple_vehicles") {
    b.green(0.0, 60.0, {W, E});
    // A dense platoon in all three lanes at 0.5 s headway; the ego in the middle of it.
    // Followers want 30 % more than the platoon speed, so IDM holds them at
    // gap = s* / sqrt(1 - 1.3^-4) behind their leaders.
    const double v = b.uniform(6.5, 7.5);
    const double s_star = 1.5 + 0.5 * v;
    const double gap = s_star / std::sqrt(1.0 - std::pow(1.0 / 1.3, 4));
    const double x0 = -town.half_x - town.west_length + b.uniform(70.0, 90.0);
    for (int lane = 0; lane < 3; ++lane)
      for (int k = -1; k <= 1; ++k) {
        const double spacing = 4.8 + gap;
        const double xc = x0 + k * spacing + (lane == 1 ? 0.0 : b.uniform(-0.5, 0.5));
        const double desired = k == 1 ? v : 1.3 * v;
        VehicleSpec& c = lane == 1 && k == 0 ? b.ego(b.route(W, 1, E, 1), b.west_arc(xc - scene::kPacifica.center_offset()), v, desired)
                                             : b.car(b.route(W, lane, E, lane), b.west_arc(xc), v, desired, 4.8);
        c.headway = 0.5;
        c.min_gap = 1.5;
      }
    b.background();
  } else if (type == "changing_lane") {
    b.green(0.0, 60.0, {W, E});
    const bool to_left = b.integer(0, 1) == 0;
    const int target = to_left ? 0 : 2;
    auto& e = b.ego(b.route(W, target, E, target), b.west_arc(-town.half_x - town.west_length + b.uniform(20.0, 40.0)), 9.0, 10.0);
    e.initial_lateral = to_left ? -w : w;  // starts in the middle lane
    e.lane_change_start = b.uniform(7.0, 10.0);
    e.lane_change_duration = b.uniform(4.5, 5.5);
    b.car(b.route(W, 1, E, 1), b.west_arc(-town.half_x - town.west_length + 5.0), 8.5, 9.0);
    b.car(b.route(W, target, E, target), b.west_arc(-town.half_x - town.west_length + 170.0), 10.0, 10.0);
    b.background();
  } else if (type == "following_lane_with_lead") {
    b.green(0.0, 60.0, {W, E});
    const int lane = b.integer(0, 2);
    const double v = b.uniform(5.0, 7.0);
    const double lead_x = -town.half_x - town.west_length + b.uniform(60.0, 90.0);
    auto& lead = b.car(b.route(W, lane, E, lane), b.west_arc(lead_x), v, v);
    auto& e = b.ego(b.route(W, lane, E, lane), b.west_arc(lead_x - 0.5 * lead.length - (2.0 + 0.7 * v) - front), v, limit);
    e.headway = 0.7;
    b.background();
  } else {
    throw std::invalid_argument("synth: unknown scenario type '" + type + "' (the 14 Val14 types are generated)");
  }
  for (const auto& v : b.plan.world.vehicles)
    if (v.is_ego) b.plan.route_roadblocks = roadblocks_of(map, v.route);
  return b.plan;
}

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

bool holds_now(const std::string& type, const scene::Map& map, const std::vector<scene::Frame>& frames, int k) {
  const scene::Frame& f = frames[static_cast<size_t>(k)];
  const EgoView e = ego_view(f);
  if (type == "starting_left_turn") return e.speed > 0.3 && in_connector_of(map, e.rear.point(), TurnKind::Left);
  if (type == "starting_right_turn") return e.speed > 0.3 && in_connector_of(map, e.rear.point(), TurnKind::Right);
  if (type == "starting_straight_traffic_light_intersection_traversal")
    return e.speed > 0.3 && in_connector_of(map, e.rear.point(), TurnKind::StraightSignalised);
  if (type == "stopping_with_lead") return e.ax < -0.6 && e.speed < 0.3 && lead_vehicle(f).gap < 6.0;
  if (type == "high_lateral_acceleration")
    return std::abs(e.ay) > 1.5 && std::abs(e.ay) < 3.0 && std::abs(e.yaw_rate) > 0.1 &&
           !map.in_layer(e.rear.point(), scene::Layer::Intersection) && !map.in_layer(e.rear.point(), scene::Layer::LaneConnector);
  if (type == "high_magnitude_speed") return e.speed > 9.0 && std::abs(e.ax) < 0.5;
  if (type == "low_magnitude_speed") return e.speed > 0.3 && e.speed < 1.2 && std::abs(e.ax) < 0.5;
  if (type == "traversing_pickup_dropoff") return e.speed > 0.3 && map.in_layer(e.center.point(), scene::Layer::Pudo);
  if (type == "waiting_for_pedestrian_to_cross") {
    if (e.speed >= 0.3) return false;
    for (const auto& o : f.objects) {
      if (o.type != scene::ObjectType::Pedestrian) continue;
      if (scene::to_local(e.rear, o.center.point()).x <= 0.0) continue;
      if (!map.in_layer(o.center.point(), scene::Layer::Crosswalk)) continue;
      if (scene::distance_to_polygon(e.box, o.center.point()) < 8.0) return true;
    }
    return false;
  }
  if (type == "behind_long_vehicle") {
    const Lead l = lead_vehicle(f, 0.5);
    return l.object && l.object->length > 8.0 && l.gap >= 3.0 && l.gap <= 10.0;
  }
  if (type == "stationary_in_traffic") return e.speed < 0.1 && vehicles_within(f, e, 8.0, -1.0) > 6;
  if (type == "near_multiple_vehicles") return e.speed > 6.0 && vehicles_within(f, e, 8.0, 0.5) > 6;
  if (type == "changing_lane") {
    const scene::Lane* lane = map.lane_at(e.rear.point());
    if (!lane || k + 1 >= static_cast<int>(frames.size())) return false;
    const auto p0 = scene::project(lane->baseline, e.rear.point());
    const auto p1 = scene::project(lane->baseline, frames[static_cast<size_t>(k + 1)].ego.rear_axle.point());
    if (std::abs(p1.lateral - p0.lateral) / 0.05 <= 0.15) return false;
    for (int j = k + 1; j < std::min(static_cast<int>(frames.size()), k + 120); ++j) {
      const scene::Lane* other = map.lane_at(frames[static_cast<size_t>(j)].ego.rear_axle.point());
      if (other && other->id != lane->id && other->roadblock_id == lane->roadblock_id && std::abs(other->lane_index - lane->lane_index) == 1)
        return true;
    }
    return false;
  }
  if (type == "following_lane_with_lead") {
    const Lead l = lead_vehicle(f, 1.0);
    return e.speed > 3.5 && l.object && l.object->speed() > 3.5 && l.gap < 7.5;
  }
  throw std::invalid_argument("trigger: unknown scenario type '" + type + "'");
}

bool is_start_type(const std::string& t) {
  return t == "starting_left_turn" || t == "starting_right_turn" || t == "starting_straight_traffic_light_intersection_traversal" ||
         t == "changing_lane";
}

}  // namespace

bool trigger_holds(const std::string& type, const scene::Map& map, const std::vector<scene::Frame>& frames, int k) {
  if (k < 0 || k >= static_cast<int>(frames.size())) return false;
  if (!holds_now(type, map, frames, k)) return false;
  if (is_start_type(type) && k >= 10 && holds_now(type, map, frames, k - 10)) return false;
  return true;
}

}  // namespace hoplan::synth
