#include "host/synth/town.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>
#include <random>
#include <set>
#include <stdexcept>

namespace hoplan::synth {

using scene::MapId;
using scene::Point;
using scene::Polygon;
using scene::Polyline;

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kGutter = 1.0;   // paved strip between the outer lane line and the kerb
constexpr double kParking = 2.6;  // kerbside parking strip instead of the gutter
constexpr double kSidewalk = 3.0;

// First id of each layer: layers never share ids, lanes and connectors least of all
// (the lane graph looks both up by one id).
enum IdBase : MapId {
  kLaneIds = 100000, kConnectorIds = 200000, kRoadblockIds = 300000, kRbcIds = 400000, kIntersectionIds = 500000,
  kStopIds = 600000, kCrosswalkIds = 700000, kWalkwayIds = 800000, kSegmentIds = 900000, kBoundaryIds = 1000000,
  kPudoIds = 1100000, kCarparkIds = 1200000, kGenericIds = 1300000, kLightIds = 1400000,
};

Point unit(Point a) {
  const double n = scene::norm(a);
  return n > 0 ? (1.0 / n) * a : Point{1, 0};
}
Point left_normal(Point u) { return {-u.y, u.x}; }
double heading_of(Point u) { return std::atan2(u.y, u.x); }

Polygon band(const Polyline& left, const Polyline& right) {
  Polygon p(left.begin(), left.end());
  p.insert(p.end(), right.rbegin(), right.rend());
  return p;
}

// Quintic Bezier from pose a to pose b with zero curvature at both ends, ~0.5 m samples.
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

// Open Chaikin corner cutting (ends kept): converges to the quadratic B-spline of the
// control polygon, tangent to its first and last legs.
Polyline chaikin(Polyline p, int iterations) {
  for (int it = 0; it < iterations && p.size() > 2; ++it) {
    Polyline q{p.front()};
    for (size_t i = 0; i + 1 < p.size(); ++i) {
      const Point a = p[i], b = p[i + 1];
      if (i > 0) q.push_back(a + 0.25 * (b - a));
      if (i + 2 < p.size()) q.push_back(a + 0.75 * (b - a));
    }
    q.push_back(p.back());
    p = std::move(q);
  }
  return p;
}

Polygon convex_hull(std::vector<Point> p) {
  std::sort(p.begin(), p.end(), [](Point a, Point b) { return a.x < b.x || (a.x == b.x && a.y < b.y); });
  if (p.size() < 3) return p;
  Polygon h(2 * p.size());
  size_t k = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    while (k >= 2 && scene::cross(h[k - 1] - h[k - 2], p[i] - h[k - 2]) <= 0) --k;
    h[k++] = p[i];
  }
  for (size_t i = p.size() - 1, t = k + 1; i-- > 0;) {
    while (k >= t && scene::cross(h[k - 1] - h[k - 2], p[i] - h[k - 2]) <= 0) --k;
    h[k++] = p[i];
  }
  h.resize(k - 1);
  return h;
}

double polyline_distance(const Polyline& a, const Polyline& b) {
  double d = INFINITY;
  for (size_t i = 0; i < a.size(); i += 2) d = std::min(d, scene::distance_to_polyline(b, a[i]));
  return d;
}

// ---------------------------------------------------------------- the road graph
struct Graph {
  std::vector<Point> nodes;
  struct Edge {
    int a, b;
    bool arterial;
    bool alive = true;
  };
  std::vector<Edge> edges;
  std::vector<std::vector<int>> incident() const {
    std::vector<std::vector<int>> inc(nodes.size());
    for (int e = 0; e < static_cast<int>(edges.size()); ++e)
      if (edges[static_cast<size_t>(e)].alive) {
        inc[static_cast<size_t>(edges[static_cast<size_t>(e)].a)].push_back(e);
        inc[static_cast<size_t>(edges[static_cast<size_t>(e)].b)].push_back(e);
      }
    return inc;
  }
  bool connected() const {
    const auto inc = incident();
    std::vector<char> seen(nodes.size(), 0);
    std::vector<int> stack{0};
    seen[0] = 1;
    size_t count = 1;
    while (!stack.empty()) {
      const int n = stack.back();
      stack.pop_back();
      for (int e : inc[static_cast<size_t>(n)]) {
        const auto& ed = edges[static_cast<size_t>(e)];
        const int m = ed.a == n ? ed.b : ed.a;
        if (!seen[static_cast<size_t>(m)]) seen[static_cast<size_t>(m)] = 1, ++count, stack.push_back(m);
      }
    }
    return count == nodes.size();
  }
};

// Smallest angle between edge directions leaving node n (radians), with `extra` added.
double min_angle_at(const Graph& g, int n, std::optional<Point> extra = std::nullopt) {
  std::vector<double> h;
  for (const auto& e : g.edges)
    if (e.alive && (e.a == n || e.b == n)) h.push_back(heading_of(g.nodes[static_cast<size_t>(e.a == n ? e.b : e.a)] - g.nodes[static_cast<size_t>(n)]));
  if (extra) h.push_back(heading_of(*extra));
  double m = 2 * kPi;
  for (size_t i = 0; i < h.size(); ++i)
    for (size_t j = i + 1; j < h.size(); ++j) m = std::min(m, std::abs(scene::wrap_angle(h[i] - h[j])));
  return m;
}


// The generator's random draws, in one stream (their order is part of the town).
struct Rng {
  std::mt19937_64 gen;
  double uniform(double a, double b) { return std::uniform_real_distribution<double>(a, b)(gen); }
  int integer(int a, int b) { return std::uniform_int_distribution<int>(a, b)(gen); }
  bool chance(double p) { return uniform(0.0, 1.0) < p; }
};

// The next free id of each layer that several steps add to.
struct Ids {
  MapId stop = kStopIds, crosswalk = kCrosswalkIds;
};

// ---- step 1: a jittered, rotated lattice with edges dropped, diagonals and exits added
struct Lattice {
  Graph g;
  std::set<int> arterial_rows, arterial_cols;
};

Lattice grow_graph(const TownParams& P, Rng& rng) {
  Lattice L;
  Graph& g = L.g;
  std::vector<double> xs{0.0}, ys{0.0};
  for (int i = 1; i < P.nodes_x; ++i) xs.push_back(xs.back() + rng.uniform(P.spacing_min, P.spacing_max));
  for (int j = 1; j < P.nodes_y; ++j) ys.push_back(ys.back() + rng.uniform(P.spacing_min, P.spacing_max));
  const double rot = rng.uniform(-kPi, kPi);
  auto rotate = [&](Point p) { return Point{std::cos(rot) * p.x - std::sin(rot) * p.y, std::sin(rot) * p.x + std::cos(rot) * p.y}; };
  const Point mid{0.5 * xs.back(), 0.5 * ys.back()};
  auto node_id = [&](int i, int j) { return j * P.nodes_x + i; };
  for (int j = 0; j < P.nodes_y; ++j)
    for (int i = 0; i < P.nodes_x; ++i) {
      const Point p = Point{xs[static_cast<size_t>(i)], ys[static_cast<size_t>(j)]} - mid +
                      Point{rng.uniform(-P.jitter, P.jitter), rng.uniform(-P.jitter, P.jitter)};
      g.nodes.push_back(rotate(p));
    }
  // Arterials: one or two grid lines each way.
  auto& rows = L.arterial_rows;
  auto& cols = L.arterial_cols;
  rows.insert(rng.integer(1, P.nodes_y - 2 > 0 ? P.nodes_y - 2 : 0));
  cols.insert(rng.integer(1, P.nodes_x - 2 > 0 ? P.nodes_x - 2 : 0));
  if (P.nodes_x > 5 && rng.chance(0.6)) cols.insert(rng.integer(1, P.nodes_x - 2));
  for (int j = 0; j < P.nodes_y; ++j)
    for (int i = 0; i + 1 < P.nodes_x; ++i) g.edges.push_back({node_id(i, j), node_id(i + 1, j), rows.count(j) > 0});
  for (int i = 0; i < P.nodes_x; ++i)
    for (int j = 0; j + 1 < P.nodes_y; ++j) g.edges.push_back({node_id(i, j), node_id(i, j + 1), cols.count(i) > 0});
  auto degree = [&](int n) {
    int d = 0;
    for (const auto& e : g.edges) d += e.alive && (e.a == n || e.b == n);
    return d;
  };
  {  // Drop lattice edges, never an arterial, never leaving a node below two roads or the graph in pieces.
    std::vector<int> order(g.edges.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
    std::shuffle(order.begin(), order.end(), rng.gen);
    const int target = static_cast<int>(P.drop_edges * static_cast<double>(g.edges.size()));
    int dropped = 0;
    for (int e : order) {
      if (dropped >= target) break;
      auto& ed = g.edges[static_cast<size_t>(e)];
      if (ed.arterial || degree(ed.a) <= 2 || degree(ed.b) <= 2) continue;
      ed.alive = false;
      if (!g.connected()) ed.alive = true;
      else ++dropped;
    }
  }
  // Diagonals through cells whose lattice edges are partly gone: the odd angles.
  for (int tries = 0, added = 0; tries < 40 && added < 3; ++tries) {
    const int i = rng.integer(0, P.nodes_x - 2), j = rng.integer(0, P.nodes_y - 2);
    const bool up = rng.chance(0.5);
    const int a = up ? node_id(i, j) : node_id(i + 1, j), b = up ? node_id(i + 1, j + 1) : node_id(i, j + 1);
    const int c = up ? node_id(i + 1, j) : node_id(i, j), d = up ? node_id(i, j + 1) : node_id(i + 1, j + 1);
    bool crosses = false;
    for (const auto& e : g.edges)
      if (e.alive && ((e.a == c && e.b == d) || (e.a == d && e.b == c))) crosses = true;
    const Point ab = g.nodes[static_cast<size_t>(b)] - g.nodes[static_cast<size_t>(a)];
    if (crosses || degree(a) > 3 || degree(b) > 3) continue;
    if (min_angle_at(g, a, ab) < 0.75 || min_angle_at(g, b, -1.0 * ab) < 0.75) continue;
    g.edges.push_back({a, b, false});
    ++added;
  }
  // Exits: stubs from some boundary nodes out of the town, for traffic entering and leaving.
  const int n0 = static_cast<int>(g.nodes.size());
  for (int n = 0; n < n0; ++n) {
    const int i = n % P.nodes_x, j = n / P.nodes_x;
    const bool edge = i == 0 || j == 0 || i == P.nodes_x - 1 || j == P.nodes_y - 1;
    const bool corner = (i == 0 || i == P.nodes_x - 1) && (j == 0 || j == P.nodes_y - 1);
    if (!edge || corner || !rng.chance(0.45)) continue;
    const Point out = unit(g.nodes[static_cast<size_t>(n)]);
    const Point dir = unit(Point{i == 0 ? -1.0 : i == P.nodes_x - 1 ? 1.0 : 0.0, j == 0 ? -1.0 : j == P.nodes_y - 1 ? 1.0 : 0.0});
    const Point d = unit(rotate(dir) + 0.1 * out);
    if (min_angle_at(g, n, d) < 0.9) continue;
    g.nodes.push_back(g.nodes[static_cast<size_t>(n)] + rng.uniform(220.0, 320.0) * d);
    g.edges.push_back({n, static_cast<int>(g.nodes.size()) - 1, rows.count(j) || cols.count(i)});
  }
  return L;
}

// ---- step 2: junctions (nodes of degree >= 3) and roads (chains of edges between them)
struct Chain {
  std::vector<int> nodes;
  bool arterial;
};

std::vector<Chain> chain_roads(const Graph& g, const std::vector<std::vector<int>>& inc, const std::vector<int>& junction_of) {
  std::vector<Chain> chains;
  std::vector<char> used(g.edges.size(), 0);
  auto walk = [&](int start, int e0) {
    Chain c{{start}, g.edges[static_cast<size_t>(e0)].arterial};
    int n = start, e = e0;
    while (true) {
      used[static_cast<size_t>(e)] = 1;
      const auto& ed = g.edges[static_cast<size_t>(e)];
      n = ed.a == n ? ed.b : ed.a;
      c.nodes.push_back(n);
      if (junction_of[static_cast<size_t>(n)] >= 0 || inc[static_cast<size_t>(n)].size() != 2) break;
      const int next = inc[static_cast<size_t>(n)][0] == e ? inc[static_cast<size_t>(n)][1] : inc[static_cast<size_t>(n)][0];
      if (used[static_cast<size_t>(next)]) break;
      e = next;
    }
    return c;
  };
  for (size_t n = 0; n < g.nodes.size(); ++n)
    if (junction_of[n] >= 0 || inc[n].size() == 1)
      for (int e : inc[n])
        if (!used[static_cast<size_t>(e)]) chains.push_back(walk(static_cast<int>(n), e));
  return chains;
}

// A road's cross-section: arterials 2-3 lanes a direction, local streets 1-2 or one-way.
RoadInfo cross_section(const Chain& c, int ja, int jb, const TownParams& P, Rng& rng) {
  RoadInfo r;
  r.major = c.arterial;
  r.junction_start = ja, r.junction_end = jb;
  if (c.arterial) {
    r.lanes_fwd = rng.integer(2, 3);
    r.lanes_bwd = rng.chance(0.7) ? r.lanes_fwd : rng.integer(2, 3);
    r.speed_limit = rng.chance(0.5) ? 13.4112 : 15.6464;  // 30 or 35 mph
  } else if (rng.chance(P.one_way_share) && ja >= 0 && jb >= 0) {
    r.lanes_fwd = rng.integer(1, 3);
    r.lanes_bwd = 0;
    r.speed_limit = 11.176;
  } else {
    r.lanes_fwd = r.lanes_bwd = rng.chance(0.7) ? 1 : 2;
    r.speed_limit = rng.chance(0.6) ? 11.176 : 13.4112;  // 25 or 30 mph
  }
  r.parking_fwd = !c.arterial && rng.chance(0.5);
  r.parking_bwd = r.lanes_bwd > 0 && !c.arterial && rng.chance(0.5);
  return r;
}

// Every junction needs two roads leading out of it (or traffic coming in on the one
// would have only the U-turn): open the one-way roads into a junction that lacks them.
void open_sinks(Town& t) {
  for (size_t ji = 0; ji < t.junctions.size(); ++ji) {
    int ways_out = 0;
    std::vector<size_t> one_way_in;
    for (size_t r = 0; r < t.roads.size(); ++r) {
      const RoadInfo& road = t.roads[r];
      if (road.junction_start == static_cast<int>(ji)) ++ways_out;  // forward lanes leave here
      if (road.junction_end == static_cast<int>(ji) && road.lanes_bwd > 0) ++ways_out;
      if (road.junction_end == static_cast<int>(ji) && road.lanes_bwd == 0) one_way_in.push_back(r);
    }
    if (ways_out < 2)
      for (size_t r : one_way_in) t.roads[r].lanes_fwd = t.roads[r].lanes_bwd = 1;
  }
}

double half_width(const RoadInfo& r, double w) { return std::max(road_extent_left(r, w), road_extent_right(r, w)); }

// Setbacks: each road end stops where it clears its neighbours at the junction; fills
// each junction's list of roads on the way.
std::vector<std::array<double, 2>> setbacks(Town& t, const Graph& g, const std::vector<Chain>& chains, const std::vector<int>& junction_of) {
  std::vector<std::array<double, 2>> setback(chains.size(), {0.0, 0.0});
  for (size_t ji = 0; ji < t.junctions.size(); ++ji) {
    struct ArmRef {
      size_t road;
      int end;  // 0 start, 1 end
      Point dir;
    };
    std::vector<ArmRef> arms;
    for (size_t r = 0; r < chains.size(); ++r)
      for (int end = 0; end < 2; ++end) {
        const auto& nodes = chains[r].nodes;
        if (junction_of[static_cast<size_t>(end ? nodes.back() : nodes.front())] != static_cast<int>(ji)) continue;
        const Point a = g.nodes[static_cast<size_t>(end ? nodes.back() : nodes.front())];
        const Point b = g.nodes[static_cast<size_t>(end ? nodes[nodes.size() - 2] : nodes[1])];
        arms.push_back({r, end, unit(b - a)});
        t.junctions[ji].roads.push_back(static_cast<int>(r));
      }
    for (const ArmRef& a : arms) {
      double d = 0.0;
      for (const ArmRef& b : arms) {
        const double delta = std::abs(scene::wrap_angle(heading_of(b.dir) - heading_of(a.dir)));
        if (&a == &b || delta > 2.4) continue;  // opposite arms never overlap
        const double hw_a = half_width(t.roads[a.road], t.lane_width), hw_b = half_width(t.roads[b.road], t.lane_width);
        d = std::max(d, (hw_b + hw_a * std::cos(delta)) / std::max(std::sin(delta), 0.3));
      }
      setback[a.road][static_cast<size_t>(a.end)] = d + 4.0;
    }
  }
  return setback;
}

// ---- step 3: a centreline with straight legs at the junctions, bulges and rounded
// bends between; a road that comes out too sharp for its width is narrowed.
void lay_centreline(RoadInfo& road, const std::vector<Point>& pts, const std::array<double, 2>& setback, double w, Rng& rng) {
  const Point u0 = unit(pts[1] - pts[0]), u1 = unit(pts[pts.size() - 2] - pts.back());
  const Point s = pts.front() + setback[0] * u0, e = pts.back() + setback[1] * u1;
  for (int attempt = 0; attempt < 3; ++attempt) {
    const double total = scene::distance(s, e);
    const double leg = std::clamp(total / 7.0, 8.0, 22.0);
    Polyline ctrl{s, s + leg * u0, s + 2 * leg * u0};
    for (size_t i = 0; i + 1 < pts.size(); ++i) {
      const Point a = i == 0 ? s + 2 * leg * u0 : pts[i], b = i + 2 == pts.size() ? e + 2 * leg * u1 : pts[i + 1];
      if (i > 0) ctrl.push_back(a);
      if (attempt < 2 && scene::distance(a, b) > 110.0 && rng.chance(0.4)) {
        const double bulge = rng.uniform(6.0, 22.0) * (rng.chance(0.5) ? 1.0 : -1.0) / (attempt + 1);
        ctrl.push_back(0.5 * (a + b) + bulge * left_normal(unit(b - a)));
      }
    }
    ctrl.push_back(e + 2 * leg * u1);
    ctrl.push_back(e + leg * u1);
    ctrl.push_back(e);
    Polyline line = scene::resample(chaikin(ctrl, 5), 1.0);
    // Laplacian passes spread the B-spline's curvature steps over a few metres.
    const size_t keep = static_cast<size_t>(leg);
    for (int pass = 0; pass < 25 && line.size() > 2 * keep + 2; ++pass)
      for (size_t i = keep; i + keep < line.size(); ++i) line[i] = 0.5 * line[i] + 0.25 * (line[i - 1] + line[i + 1]);
    road.ref = line;
    const double inner = half_width(road, w) + kSidewalk + 1.0;
    if (scene::peak_curvature(scene::resample(line, 2.0)).curvature * inner < 0.6) return;
    if (attempt == 2) {  // a sharp corner: narrow the road to one lane each way
      road.lanes_fwd = std::min(road.lanes_fwd, 1);
      road.lanes_bwd = std::min(road.lanes_bwd, 1);
      road.parking_fwd = road.parking_bwd = false;
    }
  }
}

// ---- step 4: a road's lanes and roadblocks, segment, sidewalks, parking slots, and
// sometimes a mid-block crosswalk.
void lay_road(Town& t, size_t r, Ids& ids, Rng& rng) {
  scene::MapData& m = t.map;
  RoadInfo& road = t.roads[r];
  const double w = t.lane_width, shift = one_way_shift(road, w);
  for (int dir = 0; dir < 2; ++dir) {
    const int n = dir == 0 ? road.lanes_fwd : road.lanes_bwd;
    if (n == 0) continue;
    const Polyline base = dir == 0 ? road.ref : Polyline(road.ref.rbegin(), road.ref.rend());
    scene::Roadblock rb;
    rb.id = t.id_base + kRoadblockIds + static_cast<MapId>(m.roadblocks.size());
    (dir == 0 ? road.roadblock_fwd : road.roadblock_bwd) = rb.id;
    auto& lane_ids = dir == 0 ? road.lanes_fwd_ids : road.lanes_bwd_ids;
    for (int i = 0; i < n; ++i) {
      scene::Lane l;
      l.id = t.id_base + kLaneIds + static_cast<MapId>(m.lanes.size());
      l.roadblock_id = rb.id;
      l.lane_index = i;
      l.baseline = scene::offset_polyline(base, shift - (i + 0.5) * w);
      l.left_boundary = scene::offset_polyline(base, shift - i * w);
      l.right_boundary = scene::offset_polyline(base, shift - (i + 1) * w);
      l.polygon = band(l.left_boundary, l.right_boundary);
      l.speed_limit = road.speed_limit;
      m.boundaries.push_back({t.id_base + kBoundaryIds + static_cast<MapId>(m.boundaries.size()), l.left_boundary});
      m.boundaries.push_back({t.id_base + kBoundaryIds + static_cast<MapId>(m.boundaries.size()), l.right_boundary});
      lane_ids.push_back(l.id);
      rb.lanes.push_back(l.id);
      m.lanes.push_back(std::move(l));
    }
    rb.polygon = band(scene::offset_polyline(base, shift), scene::offset_polyline(base, shift - n * w));
    m.roadblocks.push_back(std::move(rb));
  }
  const double el = road_extent_left(road, w), er = road_extent_right(road, w);
  m.road_segments.push_back({t.id_base + kSegmentIds + static_cast<MapId>(m.road_segments.size()),
                             band(scene::offset_polyline(road.ref, el), scene::offset_polyline(road.ref, -er))});
  auto sidewalk = [&](double from, double to) {
    m.walkways.push_back({t.id_base + kWalkwayIds + static_cast<MapId>(m.walkways.size()),
                          band(scene::offset_polyline(road.ref, from), scene::offset_polyline(road.ref, to))});
  };
  sidewalk(el + 0.5 + kSidewalk, el + 0.5);
  sidewalk(-er - 0.5, -er - 0.5 - kSidewalk);
  // Parking slots every 6.5 m in the strip, clear of the junction approaches.
  const double len = scene::polyline_length(road.ref);
  for (int side = 0; side < 2; ++side) {
    if (!(side == 0 ? road.parking_fwd : road.parking_bwd)) continue;
    const double lat = side == 0 ? -(er - 0.5 * kParking - 0.05) : (el - 0.5 * kParking - 0.05);
    for (double s = 22.0; s < len - 22.0; s += 6.5) {
      if (bend_curvature(road.ref, s - 6.0, s + 6.0) > kNoParkingCurvature) continue;  // no parking on bends
      const scene::Pose p = scene::pose_at(road.ref, s);
      const Point c = scene::to_global(p, {0.0, lat});
      t.parking.push_back({{c.x, c.y, side == 0 ? p.heading : scene::wrap_angle(p.heading + kPi)}});
    }
  }
  // A mid-block crosswalk on some long roads, with pedestrian stop lines both ways.
  if (len > 160.0 && rng.chance(0.3)) {
    const double s = rng.uniform(0.4, 0.6) * len;
    auto quad = [&](double s0, double s1, double l0, double l1) {
      const scene::Pose a = scene::pose_at(road.ref, s0), b = scene::pose_at(road.ref, s1);
      return Polygon{scene::to_global(a, {0, l0}), scene::to_global(b, {0, l0}), scene::to_global(b, {0, l1}), scene::to_global(a, {0, l1})};
    };
    m.crosswalks.push_back({ids.crosswalk++, quad(s - 2.5, s + 2.5, -er - 0.5, el + 0.5)});
    if (road.lanes_fwd) m.stop_lines.push_back({ids.stop++, quad(s - 4.5, s - 3.5, -road.lanes_fwd * w + shift, shift), scene::StopLineType::PedCrossing});
    if (road.lanes_bwd) m.stop_lines.push_back({ids.stop++, quad(s + 3.5, s + 4.5, 0.0, road.lanes_bwd * w), scene::StopLineType::PedCrossing});
  }
}

// Pick-up/drop-off areas over the kerb lane and its parking strip on six roads.
void lay_pickup_areas(Town& t, Rng& rng) {
  const double w = t.lane_width;
  std::vector<size_t> order(t.roads.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::shuffle(order.begin(), order.end(), rng.gen);
  for (size_t r : order) {
    const RoadInfo& road = t.roads[r];
    const double len = scene::polyline_length(road.ref);
    if (t.map.pudo.size() >= 6 || len < 120.0 || road.lanes_fwd == 0) continue;
    const double s0 = rng.uniform(30.0, len - 90.0), s1 = s0 + rng.uniform(35.0, 55.0);
    const double lat0 = one_way_shift(road, w) - (road.lanes_fwd - 1) * w, lat1 = -road_extent_right(road, w);
    Polyline a, b;
    for (double s = s0; s <= s1; s += 2.0) {
      const scene::Pose p = scene::pose_at(road.ref, s);
      a.push_back(scene::to_global(p, {0, lat0}));
      b.push_back(scene::to_global(p, {0, lat1}));
    }
    t.map.pudo.push_back({t.id_base + kPudoIds + static_cast<MapId>(t.map.pudo.size()), band(a, b)});
  }
}

// ---- step 5: a junction's polygon, control, stop lines, crosswalks, connectors,
// signal groups and conflicts.
struct Approach {
  int road;
  bool at_end;                 // the road's end lies at this junction
  std::vector<MapId> in, out;  // inbound lanes end here, outbound lanes start here (left to right)
  MapId in_rb = 0, out_rb = 0;
  scene::Pose edge;            // road end, heading away from the junction
  double el, er;               // extents left / right of the outward direction
  bool major = false;
  MapId stop_line = 0;
};

// The roads' ends at junction ji, and the junction polygon around them.
std::vector<Approach> approaches(Town& t, size_t ji) {
  const double w = t.lane_width;
  std::vector<Approach> ap;
  std::vector<Point> corners;
  for (int ri : t.junctions[ji].roads) {
    const RoadInfo& road = t.roads[static_cast<size_t>(ri)];
    for (int end = 0; end < 2; ++end) {
      if ((end ? road.junction_end : road.junction_start) != static_cast<int>(ji)) continue;
      bool dup = false;
      for (const auto& a : ap) dup |= a.road == ri && a.at_end == (end == 1);
      if (dup) continue;
      Approach a;
      a.road = ri;
      a.at_end = end == 1;
      a.in = a.at_end ? road.lanes_fwd_ids : road.lanes_bwd_ids;
      a.out = a.at_end ? road.lanes_bwd_ids : road.lanes_fwd_ids;
      a.in_rb = a.at_end ? road.roadblock_fwd : road.roadblock_bwd;
      a.out_rb = a.at_end ? road.roadblock_bwd : road.roadblock_fwd;
      // The road end, heading away from the junction.
      scene::Pose p = scene::pose_at(road.ref, a.at_end ? scene::polyline_length(road.ref) : 0.0);
      const Point tip = a.at_end ? road.ref.back() : road.ref.front();
      p.x = tip.x, p.y = tip.y;
      if (a.at_end) p.heading = scene::wrap_angle(p.heading + kPi);
      a.edge = p;
      a.el = a.at_end ? road_extent_right(road, w) : road_extent_left(road, w);
      a.er = a.at_end ? road_extent_left(road, w) : road_extent_right(road, w);
      a.major = road.major;
      // 0.5 m into the road: the junction overlaps its roads, no seam between them.
      corners.push_back(scene::to_global(p, {0.5, a.el}));
      corners.push_back(scene::to_global(p, {0.5, -a.er}));
      ap.push_back(a);
    }
  }
  t.map.intersections.push_back({t.junctions[ji].intersection, convex_hull(corners)});
  return ap;
}

// Control: busy junctions (an arterial meets) are signalised more often; without a
// priority road, or with only priority roads, priority goes to the straightest pair of arms.
Control choose_control(std::vector<Approach>& ap, const TownParams& P, Rng& rng) {
  const bool has_major = std::any_of(ap.begin(), ap.end(), [](const Approach& a) { return a.major; });
  const double u = rng.uniform(0.0, 1.0);
  const double sig = P.signal_share * (has_major ? 1.4 : 0.7);
  const Control control = u < sig                                                  ? Control::Signal
                          : u < sig + P.all_way_stop_share                         ? Control::AllWayStop
                          : u < sig + P.all_way_stop_share + P.minor_stop_share    ? Control::MinorStop
                                                                                   : Control::Uncontrolled;
  if (!has_major || std::all_of(ap.begin(), ap.end(), [](const Approach& a) { return a.major; })) {
    for (auto& a : ap) a.major = false;
    double best = -2.0;
    size_t bi = 0, bj = 1;
    for (size_t i = 0; i < ap.size(); ++i)
      for (size_t j = i + 1; j < ap.size(); ++j) {
        const double opp = -std::cos(ap[i].edge.heading - ap[j].edge.heading);
        if (opp > best) best = opp, bi = i, bj = j;
      }
    ap[bi].major = ap[bj].major = true;
  }
  return control;
}

// Stop lines (1 m deep, 3-4 m out from the junction) and crosswalks (the 3 m at its edge).
void lay_approach_furniture(Town& t, Control control, std::vector<Approach>& ap, Ids& ids) {
  scene::MapData& m = t.map;
  for (auto& a : ap) {
    auto quad = [&](double s0, double s1, double l0, double l1) {
      return Polygon{scene::to_global(a.edge, {s0, l0}), scene::to_global(a.edge, {s1, l0}), scene::to_global(a.edge, {s1, l1}),
                     scene::to_global(a.edge, {s0, l1})};
    };
    // Inbound lanes lie left of the outward direction, lane 0 nearest the centre line.
    const double in_width = static_cast<double>(a.in.size()) * t.lane_width;
    const scene::Lane* first_in = a.in.empty() ? nullptr : &m.lanes[static_cast<size_t>(a.in.front() - t.id_base - kLaneIds)];
    const double lat_left = first_in ? scene::to_local(a.edge, first_in->left_boundary.back()).y : 0.0;
    const bool stop_here = control == Control::Signal || control == Control::AllWayStop || (control == Control::MinorStop && !a.major);
    if (first_in && stop_here) {
      a.stop_line = ids.stop++;
      const auto type = control == Control::Signal ? scene::StopLineType::TrafficLight : scene::StopLineType::StopSign;
      m.stop_lines.push_back({a.stop_line, quad(3.0, 4.0, lat_left, lat_left + in_width), type});
      if (type == scene::StopLineType::TrafficLight)
        m.traffic_lights.push_back({kLightIds + a.stop_line - kStopIds, scene::to_global(a.edge, {3.5, lat_left + in_width + 0.3})});
    }
    if (control != Control::Uncontrolled) m.crosswalks.push_back({ids.crosswalk++, quad(0.0, 3.0, -a.er - 0.5, a.el + 0.5)});
  }
}

// The lane pairs to connect: turn by the change of heading (within 0.6 rad straight);
// straight lanes pair up left to right (extra inbound lanes merge into the rightmost),
// lefts from the left (a double left from 3-lane approaches), rights from the right, no
// U-turn where there is another way; every inbound lane keeps a way on.
struct Movement {
  const Approach* from;
  const Approach* to;
  Turn turn;
  std::vector<std::pair<MapId, MapId>> pairs;
};

std::vector<Movement> movements(const std::vector<Approach>& ap) {
  std::vector<Movement> all;
  for (const auto& a : ap) {
    if (a.in.empty()) continue;
    const double h_in = scene::wrap_angle(a.edge.heading + kPi);
    int straight = -1;
    double best = 0.6;
    for (size_t b = 0; b < ap.size(); ++b) {
      if (&ap[b] == &a || ap[b].out.empty()) continue;
      const double d = std::abs(scene::wrap_angle(ap[b].edge.heading - h_in));
      if (d < best) best = d, straight = static_cast<int>(b);
    }
    std::vector<Movement> mine;
    for (size_t b = 0; b < ap.size(); ++b) {
      if (&ap[b] == &a || ap[b].out.empty()) continue;
      const double d = scene::wrap_angle(ap[b].edge.heading - h_in);
      if (std::abs(d) > 2.6 && ap.size() > 2) continue;
      Movement p{&a, &ap[b], static_cast<int>(b) == straight ? Turn::Straight : d > 0 ? Turn::Left : Turn::Right, {}};
      const size_t ni = a.in.size(), no = ap[b].out.size();
      if (p.turn == Turn::Straight) {
        for (size_t i = 0; i < ni; ++i) p.pairs.push_back({a.in[i], ap[b].out[std::min(i, no - 1)]});
      } else if (p.turn == Turn::Left) {
        p.pairs.push_back({a.in.front(), ap[b].out.front()});
        if (ni >= 3 && no >= 2 && straight >= 0) p.pairs.push_back({a.in[1], ap[b].out[1]});
      } else {
        p.pairs.push_back({a.in.back(), ap[b].out.back()});
      }
      mine.push_back(std::move(p));
    }
    // A lane left without a way on joins the nearest turn.
    for (size_t i = 0; i < a.in.size(); ++i) {
      bool has = false;
      for (const auto& p : mine)
        for (const auto& pr : p.pairs) has |= pr.first == a.in[i];
      if (has) continue;
      Movement* target = nullptr;
      for (auto& p : mine)
        if ((i < a.in.size() / 2 ? p.turn == Turn::Left : p.turn == Turn::Right) || (!target && p.turn != Turn::Straight)) target = &p;
      if (target) target->pairs.push_back({a.in[i], target->turn == Turn::Left ? target->to->out.front() : target->to->out.back()});
    }
    for (auto& p : mine) all.push_back(std::move(p));
  }
  return all;
}

void lay_junction(Town& t, size_t ji, const TownParams& P, Ids& ids, Rng& rng) {
  scene::MapData& m = t.map;
  const double w = t.lane_width;
  JunctionInfo& J = t.junctions[ji];
  J.intersection = t.id_base + kIntersectionIds + static_cast<MapId>(ji);
  std::vector<Approach> ap = approaches(t, ji);
  J.control = choose_control(ap, P, rng);
  lay_approach_furniture(t, J.control, ap, ids);
  const size_t first_connector = m.lane_connectors.size();
  std::vector<MapId> straight_group_a, straight_group_b, left_group_a, left_group_b;
  const double axis = ap.empty() ? 0.0 : ap.front().edge.heading;
  for (const auto& p : movements(ap)) {
    scene::RoadblockConnector rbc;
    rbc.id = t.id_base + kRbcIds + static_cast<MapId>(m.roadblock_connectors.size());
    rbc.from_roadblock = p.from->in_rb;
    rbc.to_roadblock = p.to->out_rb;
    rbc.intersection_id = J.intersection;
    Polyline rbc_left, rbc_right;
    const RoadInfo& to_road = t.roads[static_cast<size_t>(p.to->road)];
    const RoadInfo& from_road = t.roads[static_cast<size_t>(p.from->road)];
    for (const auto& [a, b] : p.pairs) {
      if (t.lane_connector.count({a, b})) continue;
      const scene::Lane& lf = m.lanes[static_cast<size_t>(a - t.id_base - kLaneIds)];
      const scene::Lane& lt = m.lanes[static_cast<size_t>(b - t.id_base - kLaneIds)];
      scene::LaneConnector c;
      c.id = t.id_base + kConnectorIds + static_cast<MapId>(m.lane_connectors.size());
      c.roadblock_connector_id = rbc.id;
      c.from_lane = a;
      c.to_lane = b;
      c.intersection_id = J.intersection;
      c.speed_limit = p.turn == Turn::Straight ? std::min(from_road.speed_limit, to_road.speed_limit) : 8.9408;  // 20 mph in turns
      c.baseline = bezier(scene::pose_at(lf.baseline, scene::polyline_length(lf.baseline)), scene::pose_at(lt.baseline, 0.0));
      c.left_boundary = scene::offset_polyline(c.baseline, 0.5 * w);
      c.right_boundary = scene::offset_polyline(c.baseline, -0.5 * w);
      c.polygon = band(c.left_boundary, c.right_boundary);
      if (p.from->stop_line && J.control == Control::Signal) c.stop_lines = {p.from->stop_line};
      if (rbc_left.empty()) rbc_left = c.left_boundary;
      rbc_right = c.right_boundary;
      t.lane_connector[{a, b}] = c.id;
      ConnectorInfo info;
      info.junction = static_cast<int>(ji);
      info.turn = p.turn;
      info.from_road = p.from->road, info.to_road = p.to->road;
      const bool major = J.control == Control::MinorStop || J.control == Control::Uncontrolled ? p.from->major : true;
      info.rank = (major ? 2 : 0) + (p.turn == Turn::Left ? 0 : 1);
      t.connectors[c.id] = info;
      rbc.lane_connectors.push_back(c.id);
      // Signal groups by the approach's axis: along the first approach or across it.
      const bool along = std::abs(std::sin(p.from->edge.heading - axis)) < 0.5;
      auto& group = p.turn == Turn::Left ? (along ? left_group_a : left_group_b) : (along ? straight_group_a : straight_group_b);
      group.push_back(c.id);
      m.lane_connectors.push_back(std::move(c));
    }
    if (rbc.lane_connectors.empty()) continue;
    rbc.polygon = band(rbc_left, rbc_right);
    m.roadblock_connectors.push_back(std::move(rbc));
  }
  // Signals: protected lefts at 40 % of them get groups of their own.
  if (J.control == Control::Signal) {
    auto join = [](std::vector<MapId> a, const std::vector<MapId>& b) {
      a.insert(a.end(), b.begin(), b.end());
      return a;
    };
    if (rng.chance(0.4)) {
      for (auto* gr : {&left_group_a, &straight_group_a, &left_group_b, &straight_group_b})
        if (!gr->empty()) J.signal_groups.push_back(*gr);
    } else {
      for (auto gr : {join(straight_group_a, left_group_a), join(straight_group_b, left_group_b)})
        if (!gr.empty()) J.signal_groups.push_back(gr);
    }
  }
  // Conflicts: connectors of the junction whose baselines pass within 2.6 m (merges
  // included), unless they leave the same lane (those follow each other).
  for (size_t i = first_connector; i < m.lane_connectors.size(); ++i)
    for (size_t j = i + 1; j < m.lane_connectors.size(); ++j) {
      const auto& a = m.lane_connectors[i];
      const auto& b = m.lane_connectors[j];
      if (a.from_lane == b.from_lane) continue;
      scene::Aabb ba = scene::bounds(a.baseline), bb = scene::bounds(b.baseline);
      ba.x0 -= 3, ba.y0 -= 3, ba.x1 += 3, ba.y1 += 3;
      if (!ba.intersects(bb)) continue;
      if (a.to_lane == b.to_lane || polyline_distance(a.baseline, b.baseline) < 2.6) {
        t.connectors[a.id].conflicts.push_back(b.id);
        t.connectors[b.id].conflicts.push_back(a.id);
      }
    }
}

// ---- step 6: car parks beside a few roads, behind the sidewalk, with a driveway
void lay_car_parks(Town& t, Rng& rng) {
  scene::MapData& m = t.map;
  for (size_t r = 0; r < t.roads.size() && m.carparks.size() < 3; ++r) {
    const RoadInfo& road = t.roads[r];
    const double len = scene::polyline_length(road.ref);
    if (len < 140.0 || road.parking_fwd || !rng.chance(0.25)) continue;
    const double s = 0.5 * len, er = road_extent_right(road, t.lane_width);
    const scene::Pose p = scene::pose_at(road.ref, s);
    auto at = [&](double dx, double dy) { return scene::to_global(p, {dx, dy}); };
    const double back = er + 0.5 + kSidewalk + 1.0;
    m.carparks.push_back({t.id_base + kCarparkIds + static_cast<MapId>(m.carparks.size()), {at(-25, -back), at(25, -back), at(25, -back - 26), at(-25, -back - 26)}});
    m.generic_drivable.push_back(
        {t.id_base + kGenericIds + static_cast<MapId>(m.generic_drivable.size()), {at(-5, -er), at(5, -er), at(5, -back - 0.5), at(-5, -back - 0.5)}});
  }
}

// ---- step 7: simplify straight stretches, measure, move everything to UTM
void finish(Town& t) {
  scene::MapData& m = t.map;
  const double tol = 0.005;
  auto simple = [&](Polyline& l) { l = scene::simplify(l, tol); };
  for (auto& l : m.lanes) simple(l.baseline), simple(l.left_boundary), simple(l.right_boundary), l.polygon = band(l.left_boundary, l.right_boundary);
  for (auto& b : m.boundaries) simple(b.line);
  for (auto& r : m.roadblocks) r.polygon = scene::simplify(r.polygon, tol);
  for (auto& a : m.road_segments) a.polygon = scene::simplify(a.polygon, tol);
  for (auto& a : m.walkways) a.polygon = scene::simplify(a.polygon, tol);
  double area = 0.0;
  scene::Aabb box;
  for (const auto& a : m.road_segments) area += std::abs(scene::signed_area(a.polygon));
  for (const auto& a : m.intersections) area += std::abs(scene::signed_area(a.polygon));
  for (const auto& a : m.road_segments)
    for (const Point& p : a.polygon) box.add(p);
  t.drivable_km2 = area * 1e-6;
  t.extent_km2 = (box.x1 - box.x0) * (box.y1 - box.y0) * 1e-6;
  const Point o = t.origin_utm;
  auto move = [&](Polyline& l) {
    for (Point& p : l) p = p + o;
  };
  for (auto& l : m.lanes) move(l.baseline), move(l.left_boundary), move(l.right_boundary), move(l.polygon);
  for (auto& c : m.lane_connectors) move(c.baseline), move(c.left_boundary), move(c.right_boundary), move(c.polygon);
  for (auto& r : m.roadblocks) move(r.polygon);
  for (auto& r : m.roadblock_connectors) move(r.polygon);
  for (auto* v : {&m.intersections, &m.crosswalks, &m.walkways, &m.carparks, &m.road_segments, &m.generic_drivable, &m.pudo})
    for (auto& a : *v) move(a.polygon);
  for (auto& s : m.stop_lines) move(s.polygon);
  for (auto& b : m.boundaries) move(b.line);
  for (auto& tl : m.traffic_lights) tl.position = tl.position + o;
  for (auto& r : t.roads) move(r.ref);
  for (auto& j : t.junctions) j.center = j.center + o;
  for (auto& s : t.parking) s.pose.x += o.x, s.pose.y += o.y;
}

}  // namespace

double one_way_shift(const RoadInfo& r, double w) { return r.lanes_bwd == 0 ? 0.5 * r.lanes_fwd * w : 0.0; }
double road_extent_right(const RoadInfo& r, double w) {
  const double lanes = r.lanes_bwd == 0 ? 0.5 * r.lanes_fwd * w : r.lanes_fwd * w;
  return lanes + (r.parking_fwd ? kParking : kGutter);
}
double bend_curvature(const scene::Polyline& line, double s0, double s1) {
  const double len = scene::polyline_length(line);
  s0 = std::clamp(s0, 0.0, len), s1 = std::clamp(s1, 0.0, len);
  if (s1 - s0 < 1.0) return 0.0;
  double turn = 0.0, prev = scene::pose_at(line, s0).heading;
  for (double s = s0 + 1.0; s <= s1 + 1e-9; s += 1.0) {  // summed in 1 m steps: an S-bend counts both ways
    const double h = scene::pose_at(line, std::min(s, s1)).heading;
    turn += std::abs(scene::wrap_angle(h - prev));
    prev = h;
  }
  return turn / (s1 - s0);
}

double road_extent_left(const RoadInfo& r, double w) {
  const double lanes = r.lanes_bwd == 0 ? 0.5 * r.lanes_fwd * w : r.lanes_bwd * w;
  return lanes + (r.parking_bwd ? kParking : kGutter);
}

Town make_town(std::uint64_t seed, const TownParams& P, int slot) {
  if (P.nodes_x < 2 || P.nodes_y < 2) throw std::invalid_argument("town: at least 2 x 2 grid nodes");
  if (slot < 0 || slot >= kTownSlots) throw std::invalid_argument("town: slot " + std::to_string(slot) + " is not in [0, " + std::to_string(kTownSlots) + ")");
  Rng rng{std::mt19937_64(seed * 0x9E3779B97F4A7C15ull + 0x1234567ull)};
  Town t;
  t.seed = seed;
  t.lane_width = std::round(rng.uniform(3.3, 3.8) * 10.0) / 10.0;
  t.origin_utm = {664000.0 + std::round(rng.uniform(0.0, 5000.0)), 3997000.0 + std::round(rng.uniform(0.0, 5000.0))};
  // Slot k of a shared map: 10 km apart on a grid 10 wide (a town spans < 2 km and its
  // origin moves < 5 km with the seed), ids 10^7 apart (a town uses < 1.5 10^6).
  t.id_base = static_cast<MapId>(slot) * kTownSlotIds;
  t.origin_utm = t.origin_utm + scene::Point{kTownSlotSpacing * (slot % 10), kTownSlotSpacing * (slot / 10)};
  t.map.location = town_location(seed);
  t.map.version = kTownVersion;
  t.map.utm_epsg = 32611;

  const Lattice lattice = grow_graph(P, rng);                                    // 1
  const Graph& g = lattice.g;
  const auto inc = g.incident();                                                 // 2
  std::vector<int> junction_of(g.nodes.size(), -1);
  for (size_t n = 0; n < g.nodes.size(); ++n)
    if (inc[n].size() >= 3) {
      junction_of[n] = static_cast<int>(t.junctions.size());
      t.junctions.push_back({});
      t.junctions.back().center = g.nodes[n];
    }
  const std::vector<Chain> chains = chain_roads(g, inc, junction_of);
  for (const Chain& c : chains)
    t.roads.push_back(cross_section(c, junction_of[static_cast<size_t>(c.nodes.front())], junction_of[static_cast<size_t>(c.nodes.back())], P, rng));
  open_sinks(t);
  const auto setback = setbacks(t, g, chains, junction_of);
  for (size_t r = 0; r < chains.size(); ++r) {                                   // 3
    std::vector<Point> pts;
    for (int n : chains[r].nodes) pts.push_back(g.nodes[static_cast<size_t>(n)]);
    lay_centreline(t.roads[r], pts, setback[r], t.lane_width, rng);
  }
  Ids ids{t.id_base + kStopIds, t.id_base + kCrosswalkIds};
  for (size_t r = 0; r < t.roads.size(); ++r) lay_road(t, r, ids, rng);         // 4
  lay_pickup_areas(t, rng);
  for (size_t ji = 0; ji < t.junctions.size(); ++ji) lay_junction(t, ji, P, ids, rng);  // 5
  lay_car_parks(t, rng);                                                         // 6
  finish(t);                                                                     // 7
  return t;
}

}  // namespace hoplan::synth
