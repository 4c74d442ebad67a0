#include "host/synth/town.h"

#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>

namespace hoplan::synth {

using scene::MapId;
using scene::Point;
using scene::Polygon;
using scene::Polyline;

namespace {

// A closed polygon between two polylines of the same direction (left, then right reversed).
Polygon band(const Polyline& left, const Polyline& right) {
  Polygon p(left.begin(), left.end());
  p.insert(p.end(), right.rbegin(), right.rend());
  return p;
}

Polygon rect(double x0, double y0, double x1, double y1) { return {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}; }

// Quintic Bezier from pose a to pose b with zero curvature at both ends (control
// points 1, 2 on the start tangent, 3, 4 on the end tangent), so a vehicle entering it
// from a straight lane sees its yaw rate grow smoothly. Sampled every ~0.5 m.
Polyline bezier(const scene::Pose& a, const scene::Pose& b, double tangent_fraction = 0.22) {
  const double chord = std::hypot(b.x - a.x, b.y - a.y);
  const double k = tangent_fraction * chord;
  const Point ta{std::cos(a.heading), std::sin(a.heading)}, tb{std::cos(b.heading), std::sin(b.heading)};
  const Point p[6] = {a.point(), a.point() + k * ta, a.point() + 2 * k * ta, b.point() - 2 * k * tb, b.point() - k * tb, b.point()};
  static constexpr double binom[6] = {1, 5, 10, 10, 5, 1};
  const int n = std::max(8, static_cast<int>(chord / 0.5));
  Polyline out;
  for (int i = 0; i <= n; ++i) {
    const double t = static_cast<double>(i) / n, u = 1.0 - t;
    Point q{0, 0};
    for (int j = 0; j < 6; ++j) q = q + (binom[j] * std::pow(u, 5 - j) * std::pow(t, j)) * p[j];
    out.push_back(q);
  }
  return out;
}

Polyline translate(Polyline l, Point o) {
  for (Point& p : l) p = p + o;
  return l;
}
Polygon translate_polygon(Polygon l, Point o) { return translate(std::move(l), o); }

}  // namespace

Town make_town(std::uint64_t seed) {
  std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ull + 17);
  auto uniform = [&](double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); };
  Town t;
  t.lane_width = std::round(uniform(3.4, 3.8) * 10.0) / 10.0;
  t.curve_radius = std::round(uniform(55.0, 75.0));
  t.main_speed_limit = uniform(0.0, 1.0) < 0.5 ? 13.4112 : 15.6464;  // 30 or 35 mph
  t.cross_speed_limit = 11.176;
  t.west_length = std::round(uniform(250.0, 290.0));
  t.east_straight = std::round(uniform(100.0, 130.0));
  t.origin_utm = {664000.0 + std::round(uniform(0.0, 2000.0)), 3997000.0 + std::round(uniform(0.0, 2000.0))};
  const double w = t.lane_width;
  const int main_lanes = 3, cross_lanes = 2;
  // The intersection box reaches 7 m past the road edges: its corners are the kerb
  // radii that give the right turns a drivable radius of about 9 m.
  t.half_x = cross_lanes * w + 7.0;
  t.half_y = main_lanes * w + 7.0;
  scene::MapData& m = t.map;
  m.location = kTownLocation;
  m.version = "1.0." + std::to_string(seed);
  m.utm_epsg = 32611;

  // Arm reference lines, outward from the intersection edge.
  const double pi = std::numbers::pi;
  std::array<Polyline, 4> ref;
  ref[0] = scene::resample(Polyline{{-t.half_x, 0}, {-t.half_x - t.west_length, 0}}, 2.0);
  {
    // Straight, a 90-degree left bend of extent R with curvature easing in and out, north.
    const double cx = t.half_x + t.east_straight, R = t.curve_radius;
    Polyline e{{t.half_x, 0}};
    const Polyline bend = bezier({cx, 0.0, 0.0}, {cx + R, R, 0.5 * pi}, 0.3);
    e.insert(e.end(), bend.begin(), bend.end());
    e.push_back({cx + R, R + 400.0});
    ref[1] = scene::resample(e, 1.0);
  }
  ref[2] = scene::resample(Polyline{{0, -t.half_y}, {0, -t.half_y - 400.0}}, 2.0);
  ref[3] = scene::resample(Polyline{{0, t.half_y}, {0, t.half_y + 400.0}}, 2.0);
  const std::array<int, 4> lanes_of{main_lanes, main_lanes, cross_lanes, cross_lanes};
  const std::array<double, 4> limit_of{t.main_speed_limit, t.main_speed_limit, t.cross_speed_limit, t.cross_speed_limit};

  MapId next_lane = 2001, next_rb = 1001, next_boundary = 6001;
  for (int a = 0; a < 4; ++a) {
    const int n = lanes_of[a];
    // Outbound lanes lie right of the outward reference line, inbound ones right of the
    // inward line (left of the outward one).
    for (int dir = 0; dir < 2; ++dir) {
      const Polyline base = dir == 0 ? ref[a] : Polyline(ref[a].rbegin(), ref[a].rend());
      scene::Roadblock rb;
      rb.id = next_rb++;
      std::vector<MapId>& ids = dir == 0 ? t.arms[a].outbound_lanes : t.arms[a].inbound_lanes;
      (dir == 0 ? t.arms[a].outbound_roadblock : t.arms[a].inbound_roadblock) = rb.id;
      for (int i = 0; i < n; ++i) {
        scene::Lane l;
        l.id = next_lane++;
        l.roadblock_id = rb.id;
        l.lane_index = i;
        l.baseline = scene::offset_polyline(base, -(i + 0.5) * w);
        l.left_boundary = scene::offset_polyline(base, -i * w);
        l.right_boundary = scene::offset_polyline(base, -(i + 1) * w);
        l.polygon = band(l.left_boundary, l.right_boundary);
        l.speed_limit = limit_of[a];
        m.boundaries.push_back({next_boundary++, l.left_boundary});
        m.boundaries.push_back({next_boundary++, l.right_boundary});
        ids.push_back(l.id);
        rb.lanes.push_back(l.id);
        m.lanes.push_back(std::move(l));
      }
      rb.polygon = band(scene::offset_polyline(base, 0.0), scene::offset_polyline(base, -n * w));
      m.roadblocks.push_back(std::move(rb));
    }
    m.road_segments.push_back({9301 + a, band(scene::offset_polyline(ref[a], n * w), scene::offset_polyline(ref[a], -n * w))});
    // Sidewalks beside the road, 3 m wide, 0.5 m off the kerb.
    m.walkways.push_back({9101 + 2 * a, band(scene::offset_polyline(ref[a], n * w + 3.5), scene::offset_polyline(ref[a], n * w + 0.5))});
    m.walkways.push_back({9102 + 2 * a, band(scene::offset_polyline(ref[a], -n * w - 0.5), scene::offset_polyline(ref[a], -n * w - 3.5))});
  }
  m.intersections.push_back({7001, rect(-t.half_x, -t.half_y, t.half_x, t.half_y)});

  auto lane_by_id = [&](MapId id) -> const scene::Lane& {
    for (const auto& l : m.lanes)
      if (l.id == id) return l;
    throw std::logic_error("town: lane");
  };
  // Stop lines (traffic light) at each inbound lane group's end, 1 m deep, just
  // behind the approach crosswalk (3 m wide at the intersection edge).
  MapId next_stop = 8001, next_cross = 9001;
  for (int a = 0; a < 4; ++a) {
    const int n = lanes_of[a];
    const Polyline& r = ref[a];
    const scene::Pose p0 = scene::pose_at(r, 0.0);
    const Point out{std::cos(p0.heading), std::sin(p0.heading)}, left{-out.y, out.x};
    auto quad = [&](double s0, double s1, double l0, double l1) {
      const Point b = p0.point();
      return Polygon{b + s0 * out + l0 * left, b + s1 * out + l0 * left, b + s1 * out + l1 * left, b + s0 * out + l1 * left};
    };
    // Inbound lanes are on the left of the outward line: lateral [0, n w].
    t.arms[a].stop_line = next_stop;
    m.stop_lines.push_back({next_stop++, quad(3.0, 4.0, 0.0, n * w), scene::StopLineType::TrafficLight});
    m.crosswalks.push_back({next_cross++, quad(0.0, 3.0, -n * w - 0.5, n * w + 0.5)});
    m.traffic_lights.push_back({next_stop + 100, p0.point() + 3.5 * out + (n * w + 0.3) * left});
  }
  // The mid-block crosswalk on the west arm with pedestrian stop lines on both sides.
  {
    const double x = t.midblock_crosswalk_x, n = main_lanes;
    t.midblock_crosswalk = next_cross;
    m.crosswalks.push_back({next_cross++, rect(x - 2.5, -n * w - 0.5, x + 2.5, n * w + 0.5)});
    m.stop_lines.push_back({next_stop++, rect(x - 4.5, -n * w, x - 3.5, 0.0), scene::StopLineType::PedCrossing});
    m.stop_lines.push_back({next_stop++, rect(x + 3.5, 0.0, x + 4.5, n * w), scene::StopLineType::PedCrossing});
  }
  // Pick-up/drop-off area over the eastbound right lane of the west arm; car park south of it.
  t.pudo = 9401;
  m.pudo.push_back({t.pudo, rect(t.pudo_x0, -main_lanes * w, t.pudo_x1, -(main_lanes - 1) * w)});
  t.carpark = 9201;
  m.carparks.push_back({t.carpark, rect(-245.0, -main_lanes * w - 30.0, -195.0, -main_lanes * w - 4.0)});
  m.generic_drivable.push_back({9501, rect(-225.0, -main_lanes * w - 4.0, -215.0, -main_lanes * w)});  // driveway

  // Lane connectors: straight lane i -> lane i, left from the leftmost, right from the rightmost.
  const std::array<Arm, 4> opposite{Arm::East, Arm::West, Arm::North, Arm::South};
  // Left of travel for traffic arriving from arm a (heading inward).
  const std::array<Arm, 4> left_of{Arm::North, Arm::South, Arm::West, Arm::East};
  const std::array<Arm, 4> right_of{Arm::South, Arm::North, Arm::East, Arm::West};
  MapId next_conn = 4001, next_rbc = 3001;
  for (int a = 0; a < 4; ++a) {
    for (Turn turn : {Turn::Straight, Turn::Left, Turn::Right}) {
      const int b = static_cast<int>(turn == Turn::Straight ? opposite[a] : turn == Turn::Left ? left_of[a] : right_of[a]);
      const auto& in = t.arms[a].inbound_lanes;
      const auto& out = t.arms[b].outbound_lanes;
      std::vector<std::pair<MapId, MapId>> pairs;
      if (turn == Turn::Straight)
        for (size_t i = 0; i < std::min(in.size(), out.size()); ++i) pairs.push_back({in[i], out[i]});
      else if (turn == Turn::Left)
        pairs.push_back({in.front(), out.front()});
      else
        pairs.push_back({in.back(), out.back()});
      scene::RoadblockConnector rbc;
      rbc.id = next_rbc++;
      rbc.from_roadblock = t.arms[a].inbound_roadblock;
      rbc.to_roadblock = t.arms[b].outbound_roadblock;
      rbc.intersection_id = 7001;
      Polyline rbc_left, rbc_right;
      for (const auto& [from, to] : pairs) {
        const scene::Lane& lf = lane_by_id(from);
        const scene::Lane& lt = lane_by_id(to);
        scene::LaneConnector c;
        c.id = next_conn++;
        c.roadblock_connector_id = rbc.id;
        c.from_lane = from;
        c.to_lane = to;
        c.intersection_id = 7001;
        c.speed_limit = turn == Turn::Straight ? limit_of[a] : 8.9408;  // 20 mph in turns
        c.baseline = bezier(scene::pose_at(lf.baseline, scene::polyline_length(lf.baseline)), scene::pose_at(lt.baseline, 0.0));
        c.left_boundary = scene::offset_polyline(c.baseline, 0.5 * w);
        c.right_boundary = scene::offset_polyline(c.baseline, -0.5 * w);
        c.polygon = band(c.left_boundary, c.right_boundary);
        c.stop_lines = {t.arms[a].stop_line};
        if (rbc_left.empty()) rbc_left = c.left_boundary;
        rbc_right = c.right_boundary;
        t.lane_connector[{from, to}] = c.id;
        t.connector_turn[c.id] = turn;
        t.connector_from_arm[c.id] = static_cast<Arm>(a);
        rbc.lane_connectors.push_back(c.id);
        m.lane_connectors.push_back(std::move(c));
      }
      rbc.polygon = band(rbc_left, rbc_right);
      t.roadblock_connector[{a, b}] = rbc.id;
      m.roadblock_connectors.push_back(std::move(rbc));
    }
  }

  // Straight stretches need two vertices, not one every metre: simplify every line and
  // ring to 5 mm (the bend keeps its vertices). Boundaries stay identical to the lane
  // sides they were made from.
  const double tol = 0.005;
  auto simple = [&](Polyline& l) { l = scene::simplify(l, tol); };
  for (auto& l : m.lanes) simple(l.baseline), simple(l.left_boundary), simple(l.right_boundary), l.polygon = band(l.left_boundary, l.right_boundary);
  for (auto& b : m.boundaries) simple(b.line);
  for (auto& r : m.roadblocks) r.polygon = scene::simplify(r.polygon, tol);
  for (auto& a : m.road_segments) a.polygon = scene::simplify(a.polygon, tol);
  for (auto& a : m.walkways) a.polygon = scene::simplify(a.polygon, tol);

  // Local -> UTM.
  const Point o = t.origin_utm;
  for (auto& l : m.lanes) {
    l.baseline = translate(l.baseline, o), l.left_boundary = translate(l.left_boundary, o);
    l.right_boundary = translate(l.right_boundary, o), l.polygon = translate_polygon(l.polygon, o);
  }
  for (auto& c : m.lane_connectors) {
    c.baseline = translate(c.baseline, o), c.left_boundary = translate(c.left_boundary, o);
    c.right_boundary = translate(c.right_boundary, o), c.polygon = translate_polygon(c.polygon, o);
  }
  for (auto& r : m.roadblocks) r.polygon = translate_polygon(r.polygon, o);
  for (auto& r : m.roadblock_connectors) r.polygon = translate_polygon(r.polygon, o);
  for (auto* v : {&m.intersections, &m.crosswalks, &m.walkways, &m.carparks, &m.road_segments, &m.generic_drivable, &m.pudo})
    for (auto& a : *v) a.polygon = translate_polygon(a.polygon, o);
  for (auto& s : m.stop_lines) s.polygon = translate_polygon(s.polygon, o);
  for (auto& b : m.boundaries) b.line = translate(b.line, o);
  for (auto& tl : m.traffic_lights) tl.position = tl.position + o;
  return t;
}

}  // namespace hoplan::synth
