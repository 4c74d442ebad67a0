#pragma once
// Driving along lanes, below both the simulator and the planners: the lanes a rule-based
// driver follows (from the lane or connector it is in, along the route's roadblocks, then
// straight on), the lights on them, the leader ahead and the IDM. The simulator's IDM
// agents, hoplan's idm_lane and PDM-style planners and hoplan's rules share them.
#include <span>
#include <unordered_map>
#include <vector>

#include "host/scene/path.h"
#include "host/scene/scenario.h"

namespace hoplan::drive {

// The lane / connector best matching a pose: containing it (or within 3 m), preferring
// route members and the smallest heading difference. 0 if none within 10 m.
scene::MapId locate(const scene::Map& map, const scene::Pose& pose, std::span<const scene::MapId> route);
// Elements from `start` on, at least `min_length` metres (fewer if the road ends).
std::vector<scene::MapId> route_elements(const scene::Map& map, scene::MapId start, const std::vector<scene::MapId>& route,
                                         double min_length);
double element_length(const scene::Map& map, scene::MapId id);
// The roadblock (lane) or roadblock connector (connector) of a lane-graph edge; 0 if none.
scene::MapId roadblock_of(const scene::Map& map, scene::MapId edge);
// The edges leaving a lane (its connectors) or a connector (the lane it enters).
std::vector<scene::MapId> outgoing_edges(const scene::Map& map, scene::MapId edge);
// The speed limit of a lane or connector (nullopt if unknown).
std::optional<double> speed_limit(const scene::Map& map, scene::MapId id);

// The path a rule-based driver follows and where the ego is on it. The path is planned
// from the element the ego is in along the route, and planned again when the ego leaves
// its elements or fewer than `replan_within` metres of it remain ahead.
class RouteFollower {
 public:
  struct Settings {
    double plan_beyond;    // metres planned beyond the end of the ego's element
    double replan_within;  // re-plan when less than this remains ahead
    double search_back, search_ahead;  // the projection window around the last arc
  };
  void reset() { planned_ = false; }
  // The ego's arc length on the (possibly new) path; throws naming `who` if the ego is
  // on no lane.
  double update(const scene::Map& map, const std::vector<scene::MapId>& route, const scene::Pose& ego, const Settings& settings,
                const char* who);
  const scene::Path& path() const { return path_; }
  scene::MapId element() const { return element_; }  // the lane / connector the ego is in

 private:
  scene::Path path_;
  bool planned_ = false;
  double arc_ = 0.0;
  scene::MapId element_ = 0;
};

// The light status of each signalised lane connector.
using LightStatusMap = std::unordered_map<scene::MapId, scene::LightStatus>;
LightStatusMap light_status_map(std::span<const scene::TrafficLight> lights);
// Arc lengths where the path enters a lane connector whose light is red.
std::vector<double> red_stop_arcs(const scene::Path& path, const LightStatusMap& status);
std::vector<double> red_stop_arcs(const scene::Path& path, std::span<const scene::TrafficLight> lights);
// The objects whose centre lies within `radius` of p.
std::vector<scene::TrackedObject> objects_within(std::span<const scene::TrackedObject> objects, scene::Point p, double radius);

// One IDM step's acceleration (exponent 4).
struct IdmParameters {
  double target_velocity = 10.0, min_gap = 1.0, headway = 1.5, accel_max = 1.0, decel_max = 3.0;
};
double idm_acceleration(const IdmParameters& p, double v, double gap, double v_lead);

// The nearest obstacle ahead on a path: gap (from the front of a body at arc s with
// front offset `front`) and its speed along the path. Obstacles are boxes in the global
// frame; stop points are arcs.
struct Leader {
  double gap = INFINITY;
  double speed = 0.0;
};
Leader leader_on_path(const scene::Path& path, double s, double front, double half_width, const std::vector<scene::TrackedObject>& objects,
                      const std::vector<double>& stop_arcs, double horizon = 80.0);

// The highest speed at arc s0 from which braking at `decel` still takes every curve within
// `horizon` metres ahead at no more than `lat_max` of lateral acceleration: the minimum over
// arcs s of sqrt(v_curve(s)^2 + 2 decel (s - s0)), v_curve = sqrt(lat_max / k). k is the
// path's turn over 1.5 m about s (a tight turn's peak, where the path's own curvature is
// smoothed over 4 m), sampled every metre. INFINITY on a straight path.
double curve_speed_limit(const scene::Path& path, double s0, double lat_max, double decel, double horizon);

// The IDM driven along a path from arc s0 at speed v0, as nuPlan's IDM planner drives:
// every dt the leader on the path (the objects moved on at their constant velocity to that
// time, the stop arcs), the acceleration, then forward Euler. Arcs (from s0, capped at the
// path's end) and speeds of the n + 1 knots 0, dt, ..., n dt.
struct IdmProfile {
  std::vector<double> arc, speed;
};
IdmProfile idm_profile(const scene::Path& path, double s0, double v0, const std::vector<scene::TrackedObject>& objects,
                       const std::vector<double>& stop_arcs, const IdmParameters& p, double dt, int n);

}  // namespace hoplan::drive
