#pragma once
// nuplan-devkit's IDMPlanner (idm_planner.py over abstract_idm_planner.py), ported rule
// for rule; docs/simulation.md lists what is the devkit's and what is hoplan's own.
//
// 1. Once, at the first step: the starting edge (the lane or connector of the route's first
//    two roadblocks that holds the ego's centre, else the one nearest its footprint), a
//    breadth-first search over the route's lane graph to the route's last roadblock, and
//    the path: the edges' discrete baselines joined. The target speed is the first edge's
//    speed limit (10 m/s if none), or the ego's speed if that is higher. Never re-planned.
// 2. Every step: an occupancy map of every tracked object whose centre is within 40 m of
//    the ego's centre, as it is now (not moved on), plus the polygons of the route's lane
//    connectors whose light is red.
// 3. 16 forward-Euler IDM steps of 0.5 s: the leader is the nearest (to the propagated
//    ego's footprint) of the entries that meet the path ahead buffered by half the ego's
//    width, 80 m of it at 10 m/s (target speed x 8 s); its gap is that footprint distance and
//    its speed an agent's speed projected on the ego's heading (0 for static objects and
//    red lights). With no leader the path's end is one, half a car length back.
#include <string>
#include <vector>

#include "host/scene/map.h"
#include "host/scene/scenario.h"
#include "host/scene/vehicle.h"

namespace hoplan::planners::devkit_idm {

// The devkit's simulation/planner/idm_planner.yaml.
struct Parameters {
  double target_velocity = 10.0;  // m/s, free road (replaced at the first step, see above)
  double min_gap = 1.0;           // m
  double headway = 1.5;           // s
  double accel_max = 1.0, decel_max = 3.0;  // m/s^2
  int samples = 16;
  double interval = 0.5;           // s
  double occupancy_radius = 40.0;  // m, from the ego's centre
};

// The devkit's InterpolatedPath over discrete states, with the linestring of all of them
// (which the devkit projects the ego onto). Repeated states (where one edge's baseline
// ends and the next begins) are dropped from the interpolated path, as the devkit's
// create_path_from_se2 drops them, and so is its very last state (kept where only one
// state would remain, where the devkit stops with an assertion).
class EdgePath {
 public:
  EdgePath() = default;
  explicit EdgePath(std::vector<scene::Pose> states);
  double start_progress() const { return progress_.empty() ? 0.0 : progress_.front(); }
  double end_progress() const { return progress_.empty() ? 0.0 : progress_.back(); }
  double clamp(double progress) const;
  // Linear in x, y and (unwrapped) heading; progress clamped to the path.
  scene::Pose state_at(double progress) const;
  // The arc of the point of the whole linestring nearest to p (shapely's project).
  double project(scene::Point p) const;
  // trim_path: the state at `start`, the states strictly between, the state at `end`.
  scene::Polyline trim(double start, double end) const;

 private:
  std::vector<scene::Point> line_;  // every state
  std::vector<scene::Pose> states_;
  std::vector<double> progress_;
};

// The discrete path of a baseline: its vertices, each heading to its successor, the last
// repeating the one before (compute_linestring_heading).
std::vector<scene::Pose> discrete_baseline(const scene::Polyline& baseline);

// Lanes of a roadblock, lane connectors of a roadblock connector; empty if the id is
// neither.
std::vector<scene::MapId> interior_edges(const scene::Map& map, scene::MapId roadblock_or_connector);

// _get_starting_edge. A route of one roadblock (the devkit asserts two) is searched in
// that one; throws if no roadblock of the route is in the map.
scene::MapId starting_edge(const scene::Map& map, const std::vector<scene::MapId>& route, const scene::EgoState& ego);

// BreadthFirstSearch.search from `start` to an edge of the route's last roadblock at the
// route's depth; `found` false: the deepest edge reached instead, as the devkit falls back.
struct RoutePlan {
  std::vector<scene::MapId> edges;
  bool found = false;
};
RoutePlan breadth_first_route(const scene::Map& map, scene::MapId start, const std::vector<scene::MapId>& route);

// An entry of the occupancy map.
struct Occupant {
  scene::Polygon polygon;
  bool red_light = false;
  bool agent = false;  // a vehicle, pedestrian or bicycle; else a static object
  double speed = 0.0, heading = 0.0;
};
std::vector<Occupant> occupancy_map(const scene::EgoState& ego, const std::vector<scene::TrackedObject>& objects,
                                    std::span<const scene::TrafficLight> lights, const scene::Map& map,
                                    const std::vector<scene::MapId>& route_edges, double radius);

// IDMLeadAgentState: the gap is progress - length_rear.
struct Lead {
  double progress = 0.0, velocity = 0.0, length_rear = 0.0;
};
// _get_leading_object for an ego whose centre is at `center` and at `progress` on the
// path: the path ahead, `lookahead` metres of it, buffered by half the width (square
// caps) and joined with the footprint.
Lead leading_object(const EdgePath& path, double progress, const scene::Pose& center, const std::vector<Occupant>& occupants,
                    double lookahead, const scene::VehicleParameters& vehicle = scene::kPacifica);

// One forward-Euler IDM step from speed v behind `lead`: progress made and new speed (>= 0).
struct IdmStep {
  double progress = 0.0, velocity = 0.0;
};
IdmStep idm_step(const Parameters& p, double v, const Lead& lead, double dt);

}  // namespace hoplan::planners::devkit_idm
