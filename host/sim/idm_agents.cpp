// The reactive observation of CLS-R (docs/simulation.md, Simulator): the vehicles present at iteration
// 0 become IDM agents on map rails; pedestrians and static objects replay the log;
// cyclists are dropped, as in nuPlan's IDMAgents.
#include <algorithm>
#include <cmath>
#include <deque>

#include "host/drive/route_path.h"
#include "host/scene/path.h"
#include "host/scene/vehicle.h"
#include "host/sim/simulation.h"

namespace hoplan::sim {

namespace {

using scene::MapId;

struct Agent {
  scene::TrackedObject box;  // dimensions and token
  std::deque<MapId> route;
  scene::Path path;
  double s = 0.0, v = 0.0, target = 10.0;
  bool alive = true;
};

bool open_loop_type(scene::ObjectType t) {
  return t == scene::ObjectType::Pedestrian || t == scene::ObjectType::Barrier || t == scene::ObjectType::CzoneSign ||
         t == scene::ObjectType::TrafficCone || t == scene::ObjectType::GenericObject;
}

class IdmAgentsObservation : public Observation {
 public:
  IdmAgentsObservation(const scene::Scenario& s, const scene::Map& map) : s_(s), map_(map) {
    const scene::EgoState ego = initial_ego_state(s);
    std::vector<std::array<scene::Point, 4>> occupied{scene::footprint(ego.rear_axle)};
    for (const auto& o : s.at(0).objects)
      if (open_loop_type(o.type)) occupied.push_back(o.corners());
    for (const auto& o : s.at(0).objects) {
      if (o.type != scene::ObjectType::Vehicle) continue;
      // Snap to the lane (or, in an intersection, the connector) of closest heading.
      std::vector<MapId> candidates;
      for (const auto& r : map.objects_at(o.center.point(), scene::Layer::Lane)) candidates.push_back(map.id_of(r));
      if (candidates.empty() && map.in_layer(o.center.point(), scene::Layer::Intersection))
        for (const auto& r : map.objects_at(o.center.point(), scene::Layer::LaneConnector)) candidates.push_back(map.id_of(r));
      if (candidates.empty()) continue;
      MapId best = 0;
      double best_dh = INFINITY, arc = 0.0;
      for (MapId id : candidates) {
        const auto& b = *map.baseline(id);
        const auto pr = scene::project(b, o.center.point());
        const double dh = std::abs(scene::wrap_angle(scene::pose_at(b, pr.arc).heading - o.center.heading));
        if (dh < best_dh) best_dh = dh, best = id, arc = pr.arc;
      }
      Agent a;
      a.box = o;
      a.route.push_back(best);
      a.s = arc;
      a.v = std::isfinite(o.speed()) ? o.speed() : ego.speed();
      if (const auto lim = drive::speed_limit(map, best); lim && *lim > 0.0) a.target = *lim;
      extend(a, drive::light_status_map(s.at(0).lights));
      const scene::Pose p = a.path.pose(a.s);
      const scene::Point c = p.point();
      const auto box = scene::box_corners({c.x, c.y, p.heading}, o.length, o.width);
      bool overlaps = false;
      for (const auto& b : occupied) overlaps = overlaps || scene::boxes_overlap(box, b);
      if (overlaps) continue;
      occupied.push_back(box);
      agents_.push_back(std::move(a));
    }
  }

  std::vector<scene::TrackedObject> objects_at(int i) override {
    std::vector<scene::TrackedObject> out;
    for (const Agent& a : agents_) {
      if (!a.alive) continue;
      scene::TrackedObject o = a.box;
      const scene::Pose p = a.path.pose(a.s);
      o.center = p;
      o.vx = a.v * std::cos(p.heading), o.vy = a.v * std::sin(p.heading);
      out.push_back(o);
    }
    for (const auto& o : s_.at(i).objects)
      if (open_loop_type(o.type)) out.push_back(o);
    return out;
  }

  void update(int i, const scene::EgoState& ego, const std::vector<scene::TrafficLight>& lights) override {
    const double dt = static_cast<double>(s_.at(i + 1).timestamp_us - s_.at(i).timestamp_us) * 1e-6;
    const scene::Point ec = scene::center_of(ego.rear_axle);
    const drive::LightStatusMap status = drive::light_status_map(lights);
    // Obstacles every agent sees: the ego (its footprint), the open-loop objects, and
    // the other agents' projected footprints (1.5 s ahead along their paths).
    scene::TrackedObject ego_obj;
    ego_obj.track_token = "ego";
    ego_obj.type = scene::ObjectType::Vehicle;
    ego_obj.center = {ec.x, ec.y, ego.rear_axle.heading};
    ego_obj.length = scene::kPacifica.length(), ego_obj.width = scene::kPacifica.width;
    ego_obj.vx = ego.vx * std::cos(ego.rear_axle.heading), ego_obj.vy = ego.vx * std::sin(ego.rear_axle.heading);
    std::vector<scene::TrackedObject> base{ego_obj};
    for (const auto& o : s_.at(i).objects)
      if (open_loop_type(o.type)) base.push_back(o);
    std::vector<scene::TrackedObject> projected;
    for (Agent& a : agents_) {
      if (!a.alive) continue;
      if (scene::distance(a.path.pose(a.s).point(), ec) > 100.0) {
        a.alive = false;  // removed for good
        continue;
      }
      scene::TrackedObject o = a.box;
      const double ahead = a.v * 1.5;
      const scene::Pose mid = a.path.pose(a.s + 0.5 * ahead);
      o.center = mid;
      o.length = a.box.length + ahead;
      o.vx = a.v * std::cos(mid.heading), o.vy = a.v * std::sin(mid.heading);
      projected.push_back(o);
    }
    std::vector<double> accel(agents_.size(), 0.0);
    size_t pj = 0;
    for (size_t k = 0; k < agents_.size(); ++k) {
      Agent& a = agents_[k];
      if (!a.alive) continue;
      const size_t mine = pj++;
      extend(a, status);
      std::vector<scene::TrackedObject> obstacles = base;
      for (size_t q = 0; q < projected.size(); ++q)
        if (q != mine) obstacles.push_back(projected[q]);
      const std::vector<double> stops = drive::red_stop_arcs(a.path, status);
      const drive::Leader lead = drive::leader_on_path(a.path, a.s, 0.5 * a.box.length, 0.5 * a.box.width, obstacles, stops, 60.0);
      drive::IdmParameters p{a.target, 1.0, 1.5, 1.0, 2.0};
      double gap = lead.gap, v_lead = lead.speed;
      if (!std::isfinite(gap)) gap = a.path.length() - a.s - 0.5 * a.box.length, v_lead = 0.0;  // stop at the end of the path
      accel[k] = drive::idm_acceleration(p, a.v, gap, v_lead);
    }
    for (size_t k = 0; k < agents_.size(); ++k) {
      Agent& a = agents_[k];
      if (!a.alive) continue;
      a.s = std::min(a.s + a.v * dt, a.path.length());
      a.v = std::max(0.0, a.v + accel[k] * dt);
      if (const auto lim = drive::speed_limit(map_, a.route.back()); lim && *lim > 0.0) a.target = *lim;
    }
  }

 private:
  // Appends outgoing edges while less than 20 m + 1.5 s at the target speed remain:
  // signalised edges only if green, others unless red; the straightest first. At most 5.
  void extend(Agent& a, const drive::LightStatusMap& status) {
    bool changed = a.path.elements().empty();
    auto length_from = [&]() {
      double len = 0.0;
      for (MapId id : a.route) len += drive::element_length(map_, id);
      return len;
    };
    while (length_from() - a.s < 20.0 + a.target * 1.5) {
      std::vector<MapId> next;
      if (const auto* l = map_.lane(a.route.back())) next = l->outgoing;
      else if (const auto* c = map_.lane_connector(a.route.back())) next = {c->to_lane};
      MapId pick = 0;
      double best = INFINITY;
      for (MapId n : next) {
        const auto* c = map_.lane_connector(n);
        const auto it = status.find(n);
        const bool allowed = c && c->has_traffic_light() ? (it != status.end() && it->second == scene::LightStatus::Green)
                                                         : !(it != status.end() && it->second == scene::LightStatus::Red);
        if (!allowed) continue;
        const auto& b = *map_.baseline(n);
        const double curv = std::abs(scene::wrap_angle(scene::pose_at(b, std::min(3.0, scene::polyline_length(b))).heading - scene::pose_at(b, 0.0).heading));
        if (curv < best) best = curv, pick = n;
      }
      if (!pick) break;
      a.route.push_back(pick);
      changed = true;
      while (a.route.size() > 5) {
        const double front_len = drive::element_length(map_, a.route.front());
        if (a.s < front_len) break;  // never drop the segment it is on
        a.s -= front_len;
        a.route.pop_front();
      }
    }
    if (changed) a.path = scene::Path(map_, std::vector<MapId>(a.route.begin(), a.route.end()));
  }

  const scene::Scenario& s_;
  const scene::Map& map_;
  std::vector<Agent> agents_;
};

}  // namespace

std::unique_ptr<Observation> make_idm_observation(const scene::Scenario& s, const scene::Map& map) {
  return std::make_unique<IdmAgentsObservation>(s, map);
}

}  // namespace hoplan::sim
