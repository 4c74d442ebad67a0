// nuPlan's IDM planner with its idm_planner parameters: follow the route's lanes, keep
// the IDM gap to whatever is ahead on the path (agents, static objects, the stop line
// of a red connector), 16 poses at 0.5 s.
#include <cmath>
#include <optional>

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
    follower_.reset();
    target_.reset();
  }
  sim::Trajectory compute_trajectory(const sim::PlannerInput& in) override {
    const scene::Map& map = *init_.map;
    const scene::EgoState& ego = in.ego();
    // The devkit plans its path once; here it is kept while the ego is on it.
    const double s = follower_.update(map, init_.route_roadblock_ids, ego.rear_axle, {150.0, 120.0, 30.0, 60.0}, "idm");
    const scene::Path& path = follower_.path();
    const scene::MapId here = follower_.element();
    const std::vector<double> stops = red_stop_arcs(path, in.traffic_lights);
    const auto nearby = objects_within(in.objects(), ego.rear_axle.point(), 40.0);  // occupancy radius
    // As the devkit's IDM planner when it plans its path: the route's first speed limit
    // (else the 10 m/s default), or the ego's speed if that is higher.
    if (!target_) {
      double limit = IdmParameters{}.target_velocity;
      if (const auto lim = speed_limit(map, here); lim && *lim > 0.0) limit = *lim;
      target_ = std::max(limit, ego.speed());
    }
    IdmParameters p;
    p.target_velocity = *target_;
    const IdmProfile prof = idm_profile(path, s, ego.vx, nearby, stops, p, 0.5, 16);
    std::vector<sim::TrajectoryPoint> pts{{in.time_us, ego.rear_axle}};
    for (int k = 1; k <= 16; ++k) pts.push_back({in.time_us + static_cast<std::int64_t>(k) * 500'000, path.pose(s + prof.arc[k])});
    return sim::Trajectory(std::move(pts));
  }

 private:
  sim::PlannerInitialization init_;
  RouteFollower follower_;
  std::optional<double> target_;
};

}  // namespace

std::unique_ptr<sim::Planner> make_idm() { return std::make_unique<IdmPlanner>(); }

}  // namespace hoplan::planners
