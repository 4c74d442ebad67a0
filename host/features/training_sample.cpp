#include "host/features/training_sample.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "host/features/channels.h"
#include "host/scene/vehicle.h"

namespace hoplan::features {

using scene::Point;
using scene::Pose;

namespace {

constexpr int kLogStepsPerTarget = 5;  // 0.5 s at the scenario's 10 Hz

const scene::Frame& frame_at(const scene::Scenario& s, std::size_t index) {
  if (index < s.frames.size()) return s.frames[index];
  return s.future.at(index - s.frames.size());
}

// Half the stored view's side plus a car: boxes whose centre lies beyond cannot reach it.
double stored_reach() { return 0.5 * kStoredViewGrid.rows * kStoredViewGrid.resolution + 6.0; }

}  // namespace

bool has_training_future(const scene::Scenario& s, int iteration) {
  const std::size_t last = static_cast<std::size_t>(iteration) + kTargetSteps * kLogStepsPerTarget;
  return iteration >= 0 && iteration < static_cast<int>(s.frames.size()) && last < s.frames.size() + s.future.size();
}

std::vector<Pose> expert_future(const scene::Scenario& s, int iteration) {
  if (!has_training_future(s, iteration)) throw std::invalid_argument("scenario " + s.token + ": no 8 s of log after iteration " + std::to_string(iteration));
  const Pose ego = s.at(iteration).ego.rear_axle;
  std::vector<Pose> out;
  for (int j = 1; j <= kTargetSteps; ++j)
    out.push_back(scene::to_local(ego, frame_at(s, static_cast<std::size_t>(iteration + j * kLogStepsPerTarget)).ego.rear_axle));
  return out;
}

TrainingFrame make_training_frame(const scene::Map& map, const scene::Scenario& s, int iteration) {
  if (!has_training_future(s, iteration)) {
    throw std::invalid_argument("scenario " + s.token + ": iteration " + std::to_string(iteration) +
                                " has less than 8 s of log after it");
  }
  TrainingFrame f;
  f.log_name = s.log_name;
  f.scenario_token = s.token;
  f.scenario_type = s.type;
  f.iteration = iteration;
  const FeatureInput in = feature_input(s, iteration);
  build_raster_scene(map, in, kStoredViewGrid, f.scene);
  std::erase_if(f.scene.boxes, [](const kernels::RasterBox& b) { return b.channel == kChannelEgo; });
  const Pose ego = in.current->ego.rear_axle;
  f.speed = static_cast<float>(in.current->ego.speed());
  f.expert = expert_future(s, iteration);
  const double reach = stored_reach();
  for (int j = 1; j <= kTargetSteps; ++j) {
    const scene::Frame& fr = frame_at(s, static_cast<std::size_t>(iteration + j * kLogStepsPerTarget));
    std::vector<AgentBox> boxes;
    for (const auto& o : fr.objects) {
      if (!scene::is_agent(o.type)) continue;
      const Pose c = scene::to_local(ego, o.center);
      if (std::abs(c.x) > reach || std::abs(c.y) > reach) continue;
      boxes.push_back({static_cast<float>(c.x), static_cast<float>(c.y), static_cast<float>(c.heading),
                       static_cast<float>(o.length), static_cast<float>(o.width)});
    }
    f.agents.push_back(std::move(boxes));
  }
  return f;
}

Perturbation draw_perturbation(std::mt19937_64& rng, const PerturbationRange& r) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Perturbation p;
  p.x = r.x_min + (r.x_max - r.x_min) * u(rng);
  p.y = r.y_max * (2.0 * u(rng) - 1.0);
  p.heading = r.heading_max * (2.0 * u(rng) - 1.0);
  return p;
}

namespace {

// The expert's path from 5 m behind the start (so the perturbed pose projects inside a
// segment) through its T poses, with arc lengths and unwrapped headings at the vertices.
struct ExpertPath {
  std::vector<Point> pts;
  std::vector<double> arc, heading;
  explicit ExpertPath(const std::vector<Pose>& expert) {
    pts.push_back({-5.0, 0.0});
    heading.push_back(0.0);
    pts.push_back({0.0, 0.0});
    heading.push_back(0.0);
    for (const Pose& p : expert) {
      pts.push_back(p.point());
      heading.push_back(heading.back() + scene::wrap_angle(p.heading - heading.back()));
    }
    arc.push_back(0.0);
    for (std::size_t i = 1; i < pts.size(); ++i) arc.push_back(arc.back() + scene::distance(pts[i - 1], pts[i]));
  }
  double end() const { return arc.back(); }
  // Position, segment normal (left) and interpolated heading at arc a.
  void at(double a, Point& pos, Point& normal, double& psi) const {
    std::size_t i = 1;
    while (i + 1 < arc.size() && arc[i] < a) ++i;
    const double len = arc[i] - arc[i - 1];
    const double t = len > 1e-9 ? std::clamp((a - arc[i - 1]) / len, 0.0, 1.0) : 1.0;
    pos = pts[i - 1] + t * (pts[i] - pts[i - 1]);
    const Point d = pts[i] - pts[i - 1];
    const double n = scene::norm(d);
    normal = n > 1e-9 ? Point{-d.y / n, d.x / n} : Point{-std::sin(heading[i]), std::cos(heading[i])};
    psi = heading[i - 1] + t * (heading[i] - heading[i - 1]);
  }
};

double smoothstep5(double u) {
  u = std::clamp(u, 0.0, 1.0);
  return u * u * u * (10.0 + u * (-15.0 + 6.0 * u));
}

// Peak curvature, yaw rate and lateral acceleration of poses 0.5 s apart (start included).
struct Kinematics {
  double curvature = 0, yaw_rate = 0, lateral_accel = 0;
};
Kinematics kinematics(const Pose& start, const std::vector<Pose>& poses) {
  Kinematics k;
  Pose prev = start;
  for (const Pose& p : poses) {
    const double ds = scene::distance(prev.point(), p.point());
    const double dpsi = std::abs(scene::wrap_angle(p.heading - prev.heading));
    const double v = ds / kTargetStepS;
    k.yaw_rate = std::max(k.yaw_rate, dpsi / kTargetStepS);
    if (ds > 0.25) {  // below, heading changes are the log's noise, not steering
      k.curvature = std::max(k.curvature, dpsi / ds);
      k.lateral_accel = std::max(k.lateral_accel, v * v * dpsi / ds);
    }
    prev = p;
  }
  return k;
}

}  // namespace

std::optional<std::vector<Pose>> recovery_trajectory(const std::vector<Pose>& expert, const Perturbation& p,
                                                     const solver::Bounds& bounds) {
  if (expert.empty()) return std::nullopt;
  const ExpertPath path(expert);
  constexpr double kStart = 5.0;  // arc of the original ego pose on the path
  if (path.end() - kStart < kMinPerturbPathM) return std::nullopt;
  const scene::Projection q = scene::project(path.pts, {p.x, p.y});
  const double a0 = q.arc, d0 = q.lateral;
  Point pos, normal;
  double psi0;
  path.at(a0, pos, normal, psi0);
  const double tan_phi0 = std::tan(p.heading - psi0);
  // The lateral offset is taken back over kRecoveryS of the expert's mean speed (not
  // the whole horizon, which would leave the car a lane off for seconds), at least
  // kMinPerturbPathM, at most what is left of the path.
  const double mean_speed = (path.end() - kStart) / (kTargetStepS * static_cast<double>(expert.size()));
  const double span = std::clamp(kRecoveryS * mean_speed, kMinPerturbPathM, path.end() - a0);
  const double horizon = kTargetStepS * static_cast<double>(expert.size());
  std::vector<Pose> out;
  double prev_arc = a0;
  for (std::size_t j = 0; j < expert.size(); ++j) {
    const double t = kTargetStepS * static_cast<double>(j + 1);
    // The expert's own arc at step j, with the longitudinal offset decaying.
    const double expert_arc = path.arc[j + 2];
    double a = expert_arc + (a0 - kStart) * (1.0 - smoothstep5(t / horizon));
    a = std::clamp(a, prev_arc, path.end());
    if (j + 1 == expert.size()) a = path.end();
    prev_arc = a;
    const double u = std::min(1.0, (a - a0) / span);
    const double h00 = 2 * u * u * u - 3 * u * u + 1, h10 = u * u * u - 2 * u * u + u;
    const double dh00 = 6 * u * u - 6 * u, dh10 = 3 * u * u - 4 * u + 1;
    const double d = d0 * h00 + span * tan_phi0 * h10;
    const double slope = (d0 * dh00 + span * tan_phi0 * dh10) / span;  // dd / da
    double psi;
    path.at(a, pos, normal, psi);
    out.push_back({pos.x + d * normal.x, pos.y + d * normal.y, scene::wrap_angle(psi + std::atan(slope))});
  }
  out.back() = expert.back();  // exact, not up to rounding
  // No harsher than the solver allows, or than the expert itself drove.
  const Kinematics mine = kinematics({p.x, p.y, p.heading}, out), theirs = kinematics({}, expert);
  if (mine.curvature > std::max(bounds.curvature, 1.05 * theirs.curvature) ||
      mine.yaw_rate > std::max(bounds.yaw_rate, 1.05 * theirs.yaw_rate) ||
      mine.lateral_accel > std::max(bounds.lateral_accel, 1.05 * theirs.lateral_accel)) {
    return std::nullopt;
  }
  return out;
}

std::optional<TrainingFrame> perturb(const TrainingFrame& f, const Perturbation& p, const solver::Bounds& bounds) {
  auto recovery = recovery_trajectory(f.expert, p, bounds);
  if (!recovery) return std::nullopt;
  const Pose q{p.x, p.y, p.heading};
  TrainingFrame out;
  out.log_name = f.log_name;
  out.scenario_token = f.scenario_token;
  out.scenario_type = f.scenario_type;
  out.iteration = f.iteration;
  out.speed = f.speed;
  const double c = std::cos(q.heading), s = std::sin(q.heading);
  auto move = [&](kernels::Vec2 v) -> kernels::Vec2 {
    const double dx = v.x - q.x, dy = v.y - q.y;
    return {c * dx + s * dy, -s * dx + c * dy};
  };
  out.scene = f.scene;
  for (auto& poly : out.scene.polygons)
    for (auto& v : poly.points) v = move(v);
  for (auto& line : out.scene.polylines)
    for (auto& v : line.points) v = move(v);
  for (auto& b : out.scene.boxes) {
    b.center = move(b.center);
    b.heading = scene::wrap_angle(b.heading - q.heading);
  }
  for (const Pose& e : *recovery) out.expert.push_back(scene::to_local(q, e));
  for (const auto& step : f.agents) {
    std::vector<AgentBox> moved;
    moved.reserve(step.size());
    for (AgentBox b : step) {
      const kernels::Vec2 m = move({b.x, b.y});
      b.x = static_cast<float>(m.x);
      b.y = static_cast<float>(m.y);
      b.heading = static_cast<float>(scene::wrap_angle(b.heading - q.heading));
      moved.push_back(b);
    }
    out.agents.push_back(std::move(moved));
  }
  return out;
}

void splat_gaussian(const kernels::GridSpec& grid, Point p, double sigma_m, float* plane) {
  int row, col;
  if (!grid.pixel_of({p.x, p.y}, row, col)) return;
  const double sigma_px = sigma_m / grid.resolution;
  const int radius = static_cast<int>(std::ceil(3.0 * sigma_px));
  const double inv = 1.0 / (2.0 * sigma_px * sigma_px);
  for (int r = std::max(0, row - radius); r <= std::min(grid.rows - 1, row + radius); ++r) {
    for (int cc = std::max(0, col - radius); cc <= std::min(grid.cols - 1, col + radius); ++cc) {
      const double d2 = static_cast<double>((r - row) * (r - row) + (cc - col) * (cc - col));
      float& v = plane[static_cast<std::size_t>(r) * static_cast<std::size_t>(grid.cols) + static_cast<std::size_t>(cc)];
      v = std::max(v, static_cast<float>(std::exp(-d2 * inv)));
    }
  }
}

SampleBuilder::SampleBuilder() : raster_(ops::ComputeDevice()) {}

void SampleBuilder::build_input(const TrainingFrame& f, std::vector<float>& raster) {
  const kernels::GridSpec& g = kernels::kRasterGrid;
  const std::size_t plane = static_cast<std::size_t>(g.rows) * static_cast<std::size_t>(g.cols);
  // The stored primitives with the ego box, rasterized as the planner does.
  scene_.clear();
  add_ego_box(scene_);
  scene_.polygons = f.scene.polygons;
  scene_.polylines = f.scene.polylines;
  scene_.boxes.insert(scene_.boxes.end(), f.scene.boxes.begin(), f.scene.boxes.end());
  raster_.run(scene_, g, kRasterChannels, kernels::Coverage::Hard, tensor_);
  raster.assign(tensor_.data(), tensor_.data() + tensor_.size());
  std::fill_n(raster.data() + kChannelSpeed * plane, plane, speed_value(f.speed));
}

void SampleBuilder::build(const TrainingFrame& f, TrainingSample& out) {
  if (f.expert.size() != static_cast<std::size_t>(kTargetSteps) || f.agents.size() != static_cast<std::size_t>(kTargetSteps)) {
    throw std::invalid_argument("training frame " + f.scenario_token + ": expected " + std::to_string(kTargetSteps) +
                                " expert poses and agent steps");
  }
  const kernels::GridSpec& g = kernels::kRasterGrid;
  build_input(f, out.raster);
  // Trajectory.
  out.trajectory.resize(3 * kTargetSteps);
  for (int t = 0; t < kTargetSteps; ++t) {
    const Pose& e = f.expert[static_cast<std::size_t>(t)];
    out.trajectory[static_cast<std::size_t>(3 * t)] = static_cast<float>(e.x);
    out.trajectory[static_cast<std::size_t>(3 * t + 1)] = static_cast<float>(e.y);
    out.trajectory[static_cast<std::size_t>(3 * t + 2)] = static_cast<float>(e.heading);
  }
  // Heatmap.
  const kernels::GridSpec& h = kernels::kHeatmapGrid;
  const std::size_t hplane = static_cast<std::size_t>(h.rows) * static_cast<std::size_t>(h.cols);
  out.heatmap.assign(kTargetSteps * hplane, 0.0f);
  for (int t = 0; t < kTargetSteps; ++t)
    splat_gaussian(h, f.expert[static_cast<std::size_t>(t)].point(), kHeatmapSigmaM, out.heatmap.data() + static_cast<std::size_t>(t) * hplane);
  // Occupancy: one channel per step.
  scene_.clear();
  for (int t = 0; t < kTargetSteps; ++t)
    for (const AgentBox& b : f.agents[static_cast<std::size_t>(t)])
      scene_.boxes.push_back({{b.x, b.y}, b.heading, b.length, b.width, t, 1.0f});
  raster_.run(scene_, g, kTargetSteps, kernels::Coverage::Hard, tensor_);
  out.occupancy.assign(tensor_.data(), tensor_.data() + tensor_.size());
}

}  // namespace hoplan::features
