// OLS metrics (docs/simulation.md, Metrics): planner vs expert at 1 Hz for 3, 5 and 8 s horizons,
// from geometric-centre poses.
#include <algorithm>
#include <cmath>
#include <numeric>

#include "host/metrics/metrics.h"
#include "host/scene/vehicle.h"

namespace hoplan::metrics {


ScenarioMetrics open_loop_metrics(const scene::Scenario& s, const scene::Map&, const sim::SimulationHistory& h) {
  // The expert at every iteration, continued by the log's future.
  std::vector<const scene::Frame*> expert;
  for (const auto& f : s.frames) expert.push_back(&f);
  for (const auto& f : s.future) expert.push_back(&f);
  const int horizons[3] = {3, 5, 8};
  const double miss_thresholds[3] = {6.0, 8.0, 16.0};
  std::vector<double> ade, fde, ahe, fhe;
  int frames = 0, misses[3] = {0, 0, 0};
  for (size_t k = 0; k < h.samples.size(); k += 10) {
    const sim::Sample& smp = h.samples[k];
    const int i = smp.iteration;
    std::vector<double> e, hd;
    for (int j = 1; j <= 8; ++j) {
      const size_t idx = static_cast<size_t>(i + 10 * j);
      if (idx >= expert.size()) break;
      const scene::Frame& ex = *expert[idx];
      scene::Pose planned;
      scene::Pose truth = scene::center_pose(ex.ego.rear_axle);
      if (ex.timestamp_us <= smp.trajectory.end_us()) {
        planned = scene::center_pose(smp.trajectory.at(ex.timestamp_us));
      } else {
        // A trajectory shorter than 8 s: its last state against the expert at that time.
        planned = scene::center_pose(smp.trajectory.points().back().rear_axle);
        const scene::Frame& before = *expert[idx - 10];
        const double u = static_cast<double>(smp.trajectory.end_us() - before.timestamp_us) /
                         static_cast<double>(ex.timestamp_us - before.timestamp_us);
        const scene::Pose a = scene::center_pose(before.ego.rear_axle);
        truth = {a.x + u * (truth.x - a.x), a.y + u * (truth.y - a.y), scene::wrap_angle(a.heading + u * scene::wrap_angle(truth.heading - a.heading))};
        e.push_back(std::hypot(planned.x - truth.x, planned.y - truth.y));
        hd.push_back(std::abs(scene::wrap_angle(planned.heading - truth.heading)));
        break;
      }
      e.push_back(std::hypot(planned.x - truth.x, planned.y - truth.y));
      hd.push_back(std::abs(scene::wrap_angle(planned.heading - truth.heading)));
    }
    if (e.empty()) continue;
    ++frames;
    for (int q = 0; q < 3; ++q) {
      const size_t H = std::min(static_cast<size_t>(horizons[q]), e.size());
      ade.push_back(std::accumulate(e.begin(), e.begin() + static_cast<long>(H), 0.0) / static_cast<double>(H));
      fde.push_back(e[H - 1]);
      ahe.push_back(std::accumulate(hd.begin(), hd.begin() + static_cast<long>(H), 0.0) / static_cast<double>(H));
      fhe.push_back(hd[H - 1]);
      if (*std::max_element(e.begin(), e.begin() + static_cast<long>(H)) > miss_thresholds[q]) ++misses[q];
    }
  }
  auto mean = [](const std::vector<double>& v) { return v.empty() ? 0.0 : std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size()); };
  ScenarioMetrics out;
  const double m_ade = mean(ade), m_fde = mean(fde), m_ahe = mean(ahe), m_fhe = mean(fhe);
  out.metrics.push_back({"planner_expert_average_l2_error_within_bound", std::max(0.0, 1.0 - m_ade / 8.0), {{"avg_planner_expert_ADE_over_all_horizons", m_ade}}});
  out.metrics.push_back({"planner_expert_final_l2_error_within_bound", std::max(0.0, 1.0 - m_fde / 8.0), {{"avg_planner_expert_FDE_over_all_horizons", m_fde}}});
  out.metrics.push_back({"planner_expert_average_heading_error_within_bound", std::max(0.0, 1.0 - m_ahe / 0.8), {{"avg_planner_expert_AHE_over_all_horizons", m_ahe}}});
  out.metrics.push_back({"planner_expert_final_heading_error_within_bound", std::max(0.0, 1.0 - m_fhe / 0.8), {{"avg_planner_expert_FHE_over_all_horizons", m_fhe}}});
  bool ok = frames > 0;
  MetricResult miss{"planner_miss_rate_within_bound", 0.0, {}};
  for (int q = 0; q < 3; ++q) {
    const double rate = frames > 0 ? static_cast<double>(misses[q]) / frames : 1.0;
    miss.statistics.push_back({"planner_miss_rate_horizon_" + std::to_string(horizons[q]), rate});
    ok = ok && rate <= 0.3;
  }
  miss.score = ok ? 1.0 : 0.0;
  out.metrics.push_back(miss);
  out.score = aggregate_scenario(sim::Challenge::OpenLoop, out.metrics);
  return out;
}

}  // namespace hoplan::metrics
