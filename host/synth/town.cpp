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

constexpr double kGutter = 1.0;  // paved strip between the outer lane line and the kerb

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

  const double pi = std::numbers::pi;
  // The unsignalised intersection B up the north arm: the cross road goes straight
  // through; a minor road (one lane each way) crosses it with stop signs.
  const int minor_lanes = 1;
  const double bx = cross_lanes * w + 6.0, by = minor_lanes * w + 6.0;
  t.north_gap = std::round(uniform(110.0, 140.0));
  t.north_intersection_y = t.half_y + t.north_gap + by;
  const double yb = t.north_intersection_y;

  // Road pieces: a reference line, lanes right of it (forward) and left (backward).
  struct Piece {
    Polyline ref;
    int lanes;
    double limit;
    ArmInfo forward_backward;  // outbound = forward lanes, inbound = backward lanes
  };
  std::vector<Piece> pieces;
  auto add_piece = [&](Polyline ref, int lanes, double limit) {
    pieces.push_back({std::move(ref), lanes, limit, {}});
    return static_cast<int>(pieces.size()) - 1;
  };
  const int pw = add_piece(scene::resample(Polyline{{-t.half_x, 0}, {-t.half_x - t.west_length, 0}}, 2.0), main_lanes, t.main_speed_limit);
  int pe = 0;
  {
    // Straight, a 90-degree left bend of extent R with curvature easing in and out, north.
    const double cx = t.half_x + t.east_straight, R = t.curve_radius;
    Polyline e{{t.half_x, 0}};
    const Polyline bend = bezier({cx, 0.0, 0.0}, {cx + R, R, 0.5 * pi}, 0.3);
    e.insert(e.end(), bend.begin(), bend.end());
    e.push_back({cx + R, R + 400.0});
    pe = add_piece(scene::resample(e, 1.0), main_lanes, t.main_speed_limit);
  }
  const int ps = add_piece(scene::resample(Polyline{{0, -t.half_y}, {0, -t.half_y - 400.0}}, 2.0), cross_lanes, t.cross_speed_limit);
  const int pn = add_piece(scene::resample(Polyline{{0, t.half_y}, {0, yb - by}}, 2.0), cross_lanes, t.cross_speed_limit);
  const int pn2 = add_piece(scene::resample(Polyline{{0, yb + by}, {0, yb + by + 350.0}}, 2.0), cross_lanes, t.cross_speed_limit);
  const int pbw = add_piece(scene::resample(Polyline{{-bx, yb}, {-bx - 160.0, yb}}, 2.0), minor_lanes, t.cross_speed_limit);
  const int pbe = add_piece(scene::resample(Polyline{{bx, yb}, {bx + 160.0, yb}}, 2.0), minor_lanes, t.cross_speed_limit);

  MapId next_lane = 2001, next_rb = 1001, next_boundary = 6001, next_segment = 9301, next_walk = 9101;
  for (Piece& pc : pieces) {
    const int n = pc.lanes;
    for (int dir = 0; dir < 2; ++dir) {
      const Polyline base = dir == 0 ? pc.ref : Polyline(pc.ref.rbegin(), pc.ref.rend());
      scene::Roadblock rb;
      rb.id = next_rb++;
      std::vector<MapId>& ids = dir == 0 ? pc.forward_backward.outbound_lanes : pc.forward_backward.inbound_lanes;
      (dir == 0 ? pc.forward_backward.outbound_roadblock : pc.forward_backward.inbound_roadblock) = rb.id;
      for (int i = 0; i < n; ++i) {
        scene::Lane l;
        l.id = next_lane++;
        l.roadblock_id = rb.id;
        l.lane_index = i;
        l.baseline = scene::offset_polyline(base, -(i + 0.5) * w);
        l.left_boundary = scene::offset_polyline(base, -i * w);
        l.right_boundary = scene::offset_polyline(base, -(i + 1) * w);
        l.polygon = band(l.left_boundary, l.right_boundary);
        l.speed_limit = pc.limit;
        m.boundaries.push_back({next_boundary++, l.left_boundary});
        m.boundaries.push_back({next_boundary++, l.right_boundary});
        ids.push_back(l.id);
        rb.lanes.push_back(l.id);
        m.lanes.push_back(std::move(l));
      }
      rb.polygon = band(scene::offset_polyline(base, 0.0), scene::offset_polyline(base, -n * w));
      m.roadblocks.push_back(std::move(rb));
    }
    // The road segment includes a 1 m paved gutter beyond the outer lane lines.
    m.road_segments.push_back({next_segment++, band(scene::offset_polyline(pc.ref, n * w + kGutter), scene::offset_polyline(pc.ref, -n * w - kGutter))});
    // Sidewalks beside the road, 3 m wide, 0.5 m beyond the gutter.
    const double kerb = n * w + kGutter + 0.5;
    m.walkways.push_back({next_walk++, band(scene::offset_polyline(pc.ref, kerb + 3.0), scene::offset_polyline(pc.ref, kerb))});
    m.walkways.push_back({next_walk++, band(scene::offset_polyline(pc.ref, -kerb), scene::offset_polyline(pc.ref, -kerb - 3.0))});
  }
  t.arms[0] = pieces[static_cast<size_t>(pw)].forward_backward;
  t.arms[1] = pieces[static_cast<size_t>(pe)].forward_backward;
  t.arms[2] = pieces[static_cast<size_t>(ps)].forward_backward;
  t.arms[3] = pieces[static_cast<size_t>(pn)].forward_backward;
  m.intersections.push_back({7001, rect(-t.half_x, -t.half_y, t.half_x, t.half_y)});
  m.intersections.push_back({7002, rect(-bx, yb - by, bx, yb + by)});

  auto lane_by_id = [&](MapId id) -> const scene::Lane& {
    for (const auto& l : m.lanes)
      if (l.id == id) return l;
    throw std::logic_error("town: lane");
  };
  // An approach to an intersection: the lanes coming in and going out through one edge,
  // and the outward direction of that edge.
  struct Approach {
    std::vector<MapId> in, out;
    MapId in_roadblock, out_roadblock;
    Point edge;     // reference point on the intersection edge
    Point outward;  // unit vector away from the intersection
    int lanes;
  };
  auto approach_at_start = [&](int piece) {
    const Piece& pc = pieces[static_cast<size_t>(piece)];
    const scene::Pose p0 = scene::pose_at(pc.ref, 0.0);
    return Approach{pc.forward_backward.inbound_lanes, pc.forward_backward.outbound_lanes, pc.forward_backward.inbound_roadblock,
                    pc.forward_backward.outbound_roadblock, p0.point(), {std::cos(p0.heading), std::sin(p0.heading)}, pc.lanes};
  };
  auto approach_at_end = [&](int piece) {
    const Piece& pc = pieces[static_cast<size_t>(piece)];
    const double len = scene::polyline_length(pc.ref);
    const scene::Pose p1 = scene::pose_at(pc.ref, len);
    return Approach{pc.forward_backward.outbound_lanes, pc.forward_backward.inbound_lanes, pc.forward_backward.outbound_roadblock,
                    pc.forward_backward.inbound_roadblock, pc.ref.back(), {-std::cos(p1.heading), -std::sin(p1.heading)}, pc.lanes};
  };

  MapId next_stop = 8001, next_cross = 9001, next_conn = 4001, next_rbc = 3001;
  // Stop line (1 m deep, 3-4 m before the edge, across the inbound lanes), crosswalk
  // (the 3 m at the edge) and, where signalised, the traffic light of one approach.
  auto approach_furniture = [&](const Approach& a, scene::StopLineType type) {
    const Point left{-a.outward.y, a.outward.x};
    auto quad = [&](double s0, double s1, double l0, double l1) {
      const Point b = a.edge;
      return Polygon{b + s0 * a.outward + l0 * left, b + s1 * a.outward + l0 * left, b + s1 * a.outward + l1 * left,
                     b + s0 * a.outward + l1 * left};
    };
    // Inbound lanes are on the left of the outward direction: lateral [0, n w].
    const MapId id = next_stop++;
    m.stop_lines.push_back({id, quad(3.0, 4.0, 0.0, a.lanes * w), type});
    m.crosswalks.push_back({next_cross++, quad(0.0, 3.0, -a.lanes * w - kGutter - 0.5, a.lanes * w + kGutter + 0.5)});
    if (type == scene::StopLineType::TrafficLight) m.traffic_lights.push_back({id + 100, a.edge + 3.5 * a.outward + (a.lanes * w + 0.3) * left});
    return id;
  };
  // Lane connectors between approaches: straight lane i -> lane i, left from the
  // leftmost, right from the rightmost, as quintic curves.
  auto connect = [&](const Approach& from, const Approach& to, MapId intersection, std::optional<MapId> stop_line, double limit,
                     int from_arm) {
    const double cross = from.outward.x * to.outward.y - from.outward.y * to.outward.x;
    const double dot_io = from.outward.x * to.outward.x + from.outward.y * to.outward.y;
    // Travelling in = -from.outward, out = to.outward: left turn if out is left of in.
    const Turn turn = dot_io < -0.5 ? Turn::Straight : (-cross > 0.0 ? Turn::Left : Turn::Right);
    std::vector<std::pair<MapId, MapId>> pairs;
    if (turn == Turn::Straight)
      for (size_t i = 0; i < std::min(from.in.size(), to.out.size()); ++i) pairs.push_back({from.in[i], to.out[i]});
    else if (turn == Turn::Left)
      pairs.push_back({from.in.front(), to.out.front()});
    else
      pairs.push_back({from.in.back(), to.out.back()});
    scene::RoadblockConnector rbc;
    rbc.id = next_rbc++;
    rbc.from_roadblock = from.in_roadblock;
    rbc.to_roadblock = to.out_roadblock;
    rbc.intersection_id = intersection;
    Polyline rbc_left, rbc_right;
    for (const auto& [a, b] : pairs) {
      const scene::Lane& lf = lane_by_id(a);
      const scene::Lane& lt = lane_by_id(b);
      scene::LaneConnector c;
      c.id = next_conn++;
      c.roadblock_connector_id = rbc.id;
      c.from_lane = a;
      c.to_lane = b;
      c.intersection_id = intersection;
      c.speed_limit = turn == Turn::Straight ? limit : 8.9408;  // 20 mph in turns
      c.baseline = bezier(scene::pose_at(lf.baseline, scene::polyline_length(lf.baseline)), scene::pose_at(lt.baseline, 0.0));
      c.left_boundary = scene::offset_polyline(c.baseline, 0.5 * w);
      c.right_boundary = scene::offset_polyline(c.baseline, -0.5 * w);
      c.polygon = band(c.left_boundary, c.right_boundary);
      if (stop_line) c.stop_lines = {*stop_line};
      if (rbc_left.empty()) rbc_left = c.left_boundary;
      rbc_right = c.right_boundary;
      t.lane_connector[{a, b}] = c.id;
      t.connector_turn[c.id] = turn;
      if (from_arm >= 0) t.connector_from_arm[c.id] = static_cast<Arm>(from_arm);
      rbc.lane_connectors.push_back(c.id);
      m.lane_connectors.push_back(std::move(c));
    }
    rbc.polygon = band(rbc_left, rbc_right);
    m.roadblock_connectors.push_back(std::move(rbc));
  };
  // Intersection A: signalised, all four approaches, every turn.
  {
    const std::array<Approach, 4> ap{approach_at_start(pw), approach_at_start(pe), approach_at_start(ps), approach_at_start(pn)};
    std::array<MapId, 4> stops{};
    for (int a = 0; a < 4; ++a) {
      stops[static_cast<size_t>(a)] = approach_furniture(ap[static_cast<size_t>(a)], scene::StopLineType::TrafficLight);
      t.arms[static_cast<size_t>(a)].stop_line = stops[static_cast<size_t>(a)];
    }
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b)
        if (a != b)
          connect(ap[static_cast<size_t>(a)], ap[static_cast<size_t>(b)], 7001, stops[static_cast<size_t>(a)],
                  a < 2 ? t.main_speed_limit : t.cross_speed_limit, a);
  }
  // Intersection B: stop signs on the minor road only; the cross road has priority.
  {
    const std::array<Approach, 4> ap{approach_at_start(pbw), approach_at_start(pbe), approach_at_end(pn), approach_at_start(pn2)};
    for (int a = 0; a < 4; ++a) {
      const bool minor = a < 2;
      if (minor) t.stop_signs.push_back(approach_furniture(ap[static_cast<size_t>(a)], scene::StopLineType::StopSign));
    }
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b)
        if (a != b) connect(ap[static_cast<size_t>(a)], ap[static_cast<size_t>(b)], 7002, std::nullopt, t.cross_speed_limit, -1);
    t.minor_west = pieces[static_cast<size_t>(pbw)].forward_backward;
    t.minor_east = pieces[static_cast<size_t>(pbe)].forward_backward;
    t.north_beyond = pieces[static_cast<size_t>(pn2)].forward_backward;
  }
  // The mid-block crosswalk on the west arm with pedestrian stop lines on both sides.
  {
    const double x = t.midblock_crosswalk_x, n = main_lanes;
    t.midblock_crosswalk = next_cross;
    m.crosswalks.push_back({next_cross++, rect(x - 2.5, -n * w - kGutter - 0.5, x + 2.5, n * w + kGutter + 0.5)});
    m.stop_lines.push_back({next_stop++, rect(x - 4.5, -n * w, x - 3.5, 0.0), scene::StopLineType::PedCrossing});
    m.stop_lines.push_back({next_stop++, rect(x + 3.5, 0.0, x + 4.5, n * w), scene::StopLineType::PedCrossing});
  }
  // Pick-up/drop-off area over the eastbound right lane of the west arm; car park south of it.
  t.pudo = 9401;
  m.pudo.push_back({t.pudo, rect(t.pudo_x0, -main_lanes * w, t.pudo_x1, -(main_lanes - 1) * w)});
  t.carpark = 9201;
  m.carparks.push_back({t.carpark, rect(-245.0, -main_lanes * w - 30.0, -195.0, -main_lanes * w - 4.0)});
  m.generic_drivable.push_back({9501, rect(-225.0, -main_lanes * w - 4.0, -215.0, -main_lanes * w)});  // driveway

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
