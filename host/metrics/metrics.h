#pragma once
// nuPlan's scenario metrics (docs/simulation.md, Metrics), computed from a simulation history, the
// scenario (the expert) and the map, with the devkit's thresholds and mechanics, and
// aggregated into the scenario score as the weighted-average aggregator does.
#include <functional>
#include <limits>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "host/scene/map.h"
#include "host/scene/scenario.h"
#include "host/sim/simulation.h"

namespace hoplan::metrics {

struct MetricResult {
  std::string name;
  std::optional<double> score;  // nullopt: computed, not scored (feeds others)
  std::vector<std::pair<std::string, double>> statistics;
  double statistic(const std::string& key) const;
};

struct ScenarioMetrics {
  std::vector<MetricResult> metrics;
  double score = 0.0;
  // Per-frame series for reports: time (s from start), speed, speed limit (NaN where
  // unknown), TTC (inf where none), a_lon, jerk_lon, corners off drivable (0/1).
  std::map<std::string, std::vector<double>> series;
  const MetricResult& metric(const std::string& name) const;
};

// nuPlan's time to collision of one frame (time_to_collision_within_bound's): the ego's box
// (rear axle `ego`) moving at `speed` along its heading and each object's box at its
// constant velocity (agents; other objects stand), stepped 0.1 s up to 3 s: the first time
// they meet. Only objects ahead of the ego (within 30 degrees of its heading) count, or with
// `wide` (the ego in an intersection or off the route's lanes) those within 150 degrees;
// `skip` drops more (the metric: tracks already collided with). Infinity when nothing
// meets it or the ego stands (speed <= 0.005 m/s); `hit`, if given, is set to what it meets.
double frame_time_to_collision(const scene::Pose& ego, double speed, std::span<const scene::TrackedObject> objects, bool wide,
                               const std::function<bool(const scene::TrackedObject&)>& skip = {},
                               const scene::TrackedObject** hit = nullptr);

ScenarioMetrics closed_loop_metrics(const scene::Scenario& s, const scene::Map& map, const sim::SimulationHistory& h);
ScenarioMetrics open_loop_metrics(const scene::Scenario& s, const scene::Map& map, const sim::SimulationHistory& h);
ScenarioMetrics compute_metrics(sim::Challenge c, const scene::Scenario& s, const scene::Map& map, const sim::SimulationHistory& h);

// The aggregator's scenario score: product of the multiplier metrics times the weighted
// average of the others (weights: progress 5, TTC 5, speed limit 4, comfort 2; OLS:
// ADE 1, FDE 1, AHE 2, FHE 2, miss rate the multiplier).
double aggregate_scenario(sim::Challenge c, const std::vector<MetricResult>& metrics);

// ---- building blocks, exposed for golden tests
struct RouteObject {
  scene::MapId id = 0;
  bool connector = false;
  bool operator==(const RouteObject& o) const { return id == o.id && connector == o.connector; }
};
using RouteObjects = std::vector<RouteObject>;
// get_route: the lanes / lane connectors each point lies in, with the devkit's candidate
// and culling rules.
std::vector<RouteObjects> get_route(const scene::Map& map, const std::vector<scene::Point>& points);
// Per frame: the common-or-connected set of the four corners' objects (nullopt: None).
std::vector<std::optional<RouteObjects>> common_or_connected(const scene::Map& map,
                                                             const std::vector<std::array<scene::Point, 4>>& corners_fl_rl_rr_fr);

// Progress along the expert's roadblock chain (per-frame, first 0), for ego and expert.
std::vector<double> progress_along_route(const scene::Map& map, const std::vector<RouteObjects>& expert_route,
                                         const std::vector<scene::Point>& centers);

}  // namespace hoplan::metrics
