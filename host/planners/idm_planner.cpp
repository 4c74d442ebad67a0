// nuPlan's IDM planner with its idm_planner parameters: follow the route's lanes, keep
// the IDM gap to whatever is ahead on the path (agents, static objects, the stop line
// of a red connector), 16 poses at 0.5 s.
#include <cmath>
#include <optional>
#include <unordered_map>

#include "host/planners/planners.h"
#include "host/planners/route_path.h"
#include "host/scene/vehicle.h"

namespace hoplan::planners {

namespace {

class IdmPlanner : public sim::Planner {
 public:
  std::string name() const override { return "idm"; }
  void initialize(const sim::PlannerInitialization& init) override {
    init_ = init;
    path_start_ = 0;
    target_.reset();
  }
  sim::Trajectory compute_trajectory(const sim::PlannerInput& in) override {
    const scene::Map& map = *init_.map;
    const scene::EgoState& ego = in.ego();
    const scene::MapId here = locate(map, ego.rear_axle, init_.route_roadblock_ids);
    if (!here) throw std::runtime_error("idm: the ego is on no lane");
    // Keep the path while the ego is on one of its elements (the devkit plans it once).
    const bool on_path = path_start_ && std::find(path_.elements().begin(), path_.elements().end(), here) != path_.elements().end();
    if (!on_path || path_.length() - path_.project_near(ego.rear_axle.point(), hint_, 30.0, 60.0).arc < 120.0) {
      // At least 150 m beyond the element the ego is on.
      path_ = scene::Path(map, route_elements(map, here, init_.route_roadblock_ids, element_length(map, here) + 150.0));
      hint_ = 0.0;
      path_start_ = here;
    }
    double s = path_.project_near(ego.rear_axle.point(), hint_, 30.0, 60.0).arc;
    if (hint_ == 0.0 || std::abs(s - hint_) > 20.0) s = path_.project_near(ego.rear_axle.point(), path_.length() * 0.5, path_.length(), path_.length()).arc;
    hint_ = s;
    std::unordered_map<scene::MapId, scene::LightStatus> lights;
    for (const auto& l : in.traffic_lights) lights[l.lane_connector_id] = l.status;
    std::vector<double> stops;
    for (size_t k = 0; k < path_.elements().size(); ++k)
      if (auto it = lights.find(path_.elements()[k]); it != lights.end() && it->second == scene::LightStatus::Red) stops.push_back(path_.element_start(k));
    std::vector<scene::TrackedObject> nearby;
    for (const auto& o : in.objects())
      if (scene::distance(o.center.point(), ego.rear_axle.point()) < 40.0) nearby.push_back(o);  // occupancy radius
    // As the devkit's IDM planner when it plans its path: the route's first speed limit
    // (else the 10 m/s default), or the ego's speed if that is higher.
    if (!target_) {
      double limit = IdmParameters{}.target_velocity;
      if (const auto lim = speed_limit(map, here); lim && *lim > 0.0) limit = *lim;
      target_ = std::max(limit, ego.speed());
    }
    IdmParameters p;
    p.target_velocity = *target_;
    std::vector<sim::TrajectoryPoint> pts{{in.time_us, ego.rear_axle}};
    double v = ego.vx, arc = s;
    const double dt = 0.5;
    for (int k = 1; k <= 16; ++k) {
      // Agents move on at their current velocity over the horizon.
      std::vector<scene::TrackedObject> moved = nearby;
      for (auto& o : moved) o.center.x += o.vx * dt * (k - 1), o.center.y += o.vy * dt * (k - 1);
      const Leader lead = leader_on_path(path_, arc, scene::kPacifica.front_length, 0.5 * scene::kPacifica.width, moved, stops);
      const double a = idm_acceleration(p, v, lead.gap, lead.speed);
      // Forward Euler, as the devkit's IDMPolicy.
      arc = std::min(arc + v * dt, path_.length());
      v = std::max(0.0, v + a * dt);
      pts.push_back({in.time_us + static_cast<std::int64_t>(k) * 500'000, path_.pose(arc)});
    }
    return sim::Trajectory(std::move(pts));
  }

 private:
  sim::PlannerInitialization init_;
  scene::Path path_;
  scene::MapId path_start_ = 0;
  double hint_ = 0.0;
  std::optional<double> target_;
};

}  // namespace

std::unique_ptr<sim::Planner> make_idm() { return std::make_unique<IdmPlanner>(); }

}  // namespace hoplan::planners
