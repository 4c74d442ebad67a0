// Lane / route association (docs/simulation.md, Metrics), after nuPlan's metrics/utils/route_extractor.py.
#include <algorithm>
#include <set>

#include "host/metrics/metrics.h"
#include "host/metrics/route_detail.h"
#include "host/scene/vehicle.h"

namespace hoplan::metrics {

using scene::Point;

namespace detail {

const scene::Polygon& polygon(const scene::Map& m, const RouteObject& o) {
  static const scene::Polygon empty;
  if (o.connector) {
    const auto* c = m.lane_connector(o.id);
    return c ? c->polygon : empty;
  }
  const auto* l = m.lane(o.id);
  return l ? l->polygon : empty;
}

const scene::Polyline& baseline(const scene::Map& m, const RouteObject& o) {
  static const scene::Polyline empty;
  const scene::Polyline* b = m.baseline(o.id);
  return b ? *b : empty;
}

bool contains(const scene::Map& m, const RouteObject& o, Point p) {
  const auto& poly = polygon(m, o);
  return poly.size() >= 3 && scene::contains(poly, p);
}

namespace {
// A lane's connectors, or a connector's lane, in one direction of the lane graph.
RouteObjects edges(const scene::Map& m, const RouteObject& o, bool out) {
  RouteObjects r;
  if (o.connector) {
    if (const auto* c = m.lane_connector(o.id)) r.push_back({out ? c->to_lane : c->from_lane, false});
  } else if (const auto* l = m.lane(o.id)) {
    for (auto id : out ? l->outgoing : l->incoming) r.push_back({id, true});
  }
  return r;
}
}  // namespace

RouteObjects outgoing(const scene::Map& m, const RouteObject& o) { return edges(m, o, true); }
RouteObjects incoming(const scene::Map& m, const RouteObject& o) { return edges(m, o, false); }

scene::MapId roadblock_of(const scene::Map& m, const RouteObject& o) {
  if (o.connector) {
    const auto* c = m.lane_connector(o.id);
    return c ? c->roadblock_connector_id : 0;
  }
  const auto* l = m.lane(o.id);
  return l ? l->roadblock_id : 0;
}

RouteObjects current_route_objects(const scene::Map& m, Point p) {
  if (const scene::Lane* l = m.lane_at(p)) return {{l->id, false}};
  RouteObjects out;
  for (const auto& r : m.objects_at(p, scene::Layer::LaneConnector)) out.push_back({m.id_of(r), true});
  std::sort(out.begin(), out.end(), [](const RouteObject& a, const RouteObject& b) { return a.id < b.id; });
  return out;
}

RouteObjects with_candidates(const scene::Map& m, Point p, const RouteObjects& candidates) {
  RouteObjects out;
  for (const auto& c : candidates)
    if (contains(m, c, p)) out.push_back(c);
  if (out.empty() && candidates.size() == 1)
    for (const auto& n : outgoing(m, candidates[0]))
      if (contains(m, n, p)) out.push_back(n);
  return out;
}

bool has(const RouteObjects& v, const RouteObject& o) { return std::find(v.begin(), v.end(), o) != v.end(); }

}  // namespace detail

using namespace detail;

std::vector<RouteObjects> get_route(const scene::Map& m, const std::vector<Point>& points) {
  std::vector<RouteObjects> route;
  RouteObjects cur;
  for (size_t ind = 0; ind < points.size(); ++ind) {
    const Point p = points[ind];
    if (!cur.empty()) cur = with_candidates(m, p, cur);
    if (cur.empty()) {
      cur = current_route_objects(m, p);
      // A pose slipping into an unrelated connector near the previous one stays with it.
      if (ind > 1 && !route.back().empty() && route.back()[0].connector &&
          ((!cur.empty() && cur[0].connector) || (cur.empty() && m.in_layer(p, scene::Layer::Intersection)))) {
        RouteObjects near;
        for (const auto& o : route.back())
          if (scene::distance_to_polygon(polygon(m, o), p) < 5.0) near.push_back(o);
        if (!near.empty()) cur = near;
      }
    }
    route.push_back(cur);
  }
  // Cull multiple connectors backwards with the lane ego ends up in.
  std::vector<RouteObjects> rev(route.rbegin(), route.rend());
  for (size_t ind = 1; ind < rev.size(); ++ind) {
    RouteObjects& curr = rev[ind];
    if (curr.size() <= 1) continue;
    const RouteObjects& next = rev[ind - 1];
    if (curr.size() > next.size() && std::all_of(next.begin(), next.end(), [&](const RouteObject& o) { return has(curr, o); }))
      curr = next;
    if (curr.size() <= 1) continue;
    if (!next.empty() && !next[0].connector) {
      const RouteObjects inc = incoming(m, next[0]);
      RouteObjects keep;
      for (const auto& o : curr)
        if (has(inc, o)) keep.push_back(o);
      if (!keep.empty()) curr = keep;
    }
  }
  return {rev.rbegin(), rev.rend()};
}

namespace {

using IdSet = std::set<std::pair<bool, scene::MapId>>;
IdSet ids_of(const RouteObjects& v) {
  IdSet s;
  for (const auto& o : v) s.insert({o.connector, o.id});
  return s;
}
IdSet edges_of(const scene::Map& m, const RouteObjects& v, bool out) {
  IdSet s;
  for (const auto& o : v)
    for (const auto& e : out ? outgoing(m, o) : incoming(m, o)) s.insert({e.connector, e.id});
  return s;
}
IdSet intersect(const IdSet& a, const IdSet& b) {
  IdSet r;
  std::set_intersection(a.begin(), a.end(), b.begin(), b.end(), std::inserter(r, r.begin()));
  return r;
}
IdSet unite(const IdSet& a, const IdSet& b) {
  IdSet r = a;
  r.insert(b.begin(), b.end());
  return r;
}
RouteObjects to_objects(const IdSet& s) {
  RouteObjects r;
  for (const auto& [c, id] : s) r.push_back({id, c});
  return r;
}

std::optional<RouteObjects> common_or_connecting(const scene::Map& m, const std::array<RouteObjects, 4>& c) {
  int empty = 0;
  for (const auto& v : c) empty += v.empty();
  if (empty == 4) return RouteObjects{};
  if (empty > 0) return std::nullopt;
  const IdSet fl = ids_of(c[0]), rl = ids_of(c[1]), rr = ids_of(c[2]), fr = ids_of(c[3]);
  const IdSet common = intersect(intersect(fl, rl), intersect(rr, fr));
  if (!common.empty()) return to_objects(common);
  const IdSet rr_or_out = unite(rr, edges_of(m, c[2], true));
  const IdSet rl_or_out = unite(rl, edges_of(m, c[1], true));
  const IdSet rear = unite(intersect(rl, rr_or_out), intersect(rr, rl_or_out));
  if (rear.empty()) return std::nullopt;
  const IdSet fl_or_in = unite(fl, edges_of(m, c[0], false));
  const IdSet fr_or_in = unite(fr, edges_of(m, c[3], false));
  const IdSet connecting = intersect(intersect(fl_or_in, rr_or_out), intersect(fr_or_in, rl_or_out));
  if (!connecting.empty()) return to_objects(connecting);
  return std::nullopt;
}

}  // namespace

std::vector<std::optional<RouteObjects>> common_or_connected(const scene::Map& m, const std::vector<std::array<Point, 4>>& corners) {
  std::vector<std::optional<RouteObjects>> out;
  RouteObjects candidates;
  for (size_t ind = 0; ind < corners.size(); ++ind) {
    std::array<RouteObjects, 4> route;
    RouteObjects next_candidates;
    for (int k = 0; k < 4; ++k) {
      RouteObjects r;
      if (!candidates.empty()) r = with_candidates(m, corners[ind][static_cast<size_t>(k)], candidates);
      if (r.empty()) {
        r = current_route_objects(m, corners[ind][static_cast<size_t>(k)]);
        if (ind == 1)  // the devkit's quirk: only on the second frame
          for (const auto& o : r)
            if (!has(candidates, o)) candidates.push_back(o);
      }
      for (const auto& o : r)
        if (!has(next_candidates, o)) next_candidates.push_back(o);
      route[static_cast<size_t>(k)] = r;
    }
    out.push_back(common_or_connecting(m, route));
    candidates = next_candidates;
  }
  return out;
}

std::vector<double> progress_along_route(const scene::Map& m, const std::vector<RouteObjects>& expert_route, const std::vector<Point>& centers) {
  // The roadblock chain of the simplified expert route, each with the baseline of its first object.
  struct Node {
    const scene::Polygon* block;
    const scene::Polyline* baseline;
  };
  std::vector<Node> chain;
  scene::MapId prev = -1;
  for (const auto& r : expert_route) {
    if (r.empty()) continue;
    const scene::MapId rb = roadblock_of(m, r[0]);
    if (rb == prev) continue;
    prev = rb;
    const scene::Polygon* poly = nullptr;
    if (r[0].connector) {
      if (const auto* x = m.roadblock_connector(rb)) poly = &x->polygon;
    } else if (const auto* x = m.roadblock(rb)) {
      poly = &x->polygon;
    }
    if (poly) chain.push_back({poly, &baseline(m, r[0])});
  }
  std::vector<double> progress{0.0};
  if (chain.empty()) return progress;
  auto dist_to_start = [](const scene::Polyline& b, Point p) { return scene::project(b, p).arc; };
  size_t cur = 0;
  double prev_dist = 0.0;
  bool have_prev = false;
  for (const Point& p : centers) {
    if (!have_prev || prev_dist == 0.0) {  // the devkit tests `not prev_distance_to_start`: 0.0 resets too
      prev_dist = dist_to_start(*chain[cur].baseline, p);
      have_prev = true;
    }
    if (scene::contains(*chain[cur].block, p)) {
      const double d = dist_to_start(*chain[cur].baseline, p);
      progress.push_back(d - prev_dist);
      prev_dist = d;
      continue;
    }
    size_t next = cur + 1;
    double skipped_progress = 0.0;
    std::optional<size_t> skipped;
    bool found = false;
    while (next < chain.size()) {
      if (scene::contains(*chain[next].block, p)) {
        // Remaining length in the old block, plus skipped blocks, plus the offset in the new one.
        const Point last = chain[cur].baseline->back();
        const double in_prev = dist_to_start(*chain[cur].baseline, last) - prev_dist;
        cur = next;
        prev_dist = dist_to_start(*chain[cur].baseline, last);
        const double d = dist_to_start(*chain[cur].baseline, p);
        progress.push_back(d - prev_dist + in_prev + skipped_progress);
        prev_dist = d;
        found = true;
        break;
      }
      if (skipped) {
        const Point last = chain[cur].baseline->back();
        cur = *skipped;
        const double start = dist_to_start(*chain[cur].baseline, last);
        const Point end = chain[cur].baseline->back();
        skipped_progress += dist_to_start(*chain[cur].baseline, end) - start;
      }
      skipped = next;
      ++next;
    }
    if (!found) progress.push_back(0.0);
  }
  return progress;
}

}  // namespace hoplan::metrics
