#pragma once
// What training needs of one instant of a log (paper §3.6, §4), and the targets built
// from it:
//   - a TrainingFrame holds the raster's primitives (channels 1-4) in the ego frame at
//     t0, clipped to a view wide enough for any perturbation, the ego speed, the expert's
//     future poses and every agent's future boxes. It is what the training cache stores:
//     the raster is rebuilt from it on the fly, since a perturbed ego pose moves the
//     whole frame.
//   - perturb() moves the ego (ChauffeurNet-style) and fits a smooth, feasible path back
//     to the expert's end point; every primitive and target is re-expressed in the new
//     frame.
//   - make_sample() rasterizes the input (the planner's own raster code) and the three
//     targets: trajectory [T, 3], heatmap [T, 448, 448], occupancy [T, 224, 224].
#include <cstdint>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "host/features/raster_features.h"
#include "host/scene/scenario.h"
#include "host/solver/problem.h"
#include "kernels/raster.h"

namespace hoplan::features {

inline constexpr int kTargetSteps = 16;          // T: 8 s at 0.5 s
inline constexpr double kTargetStepS = 0.5;
// The heatmap target's Gaussian: sigma 1 m (4 px at 0.25 m/px), about the spread of
// where drivers hold a car within a lane, and wide enough that the post-solver's
// heatmap attraction has a slope across a car's width.
inline constexpr double kHeatmapSigmaM = 1.0;
// The stored view: the raster grid widened so that after any perturbation (1 m,
// 0.25 rad) the 112 m square still lies inside what was stored (corner at 79 m turns
// to 69 m from the axis).
inline constexpr kernels::GridSpec kStoredViewGrid{304, 304, 0.5, 0.0, 0.0};

struct AgentBox {
  float x = 0, y = 0, heading = 0, length = 0, width = 0;  // geometric centre, ego frame at t0
};

struct TrainingFrame {
  std::string log_name, scenario_token, scenario_type;
  int iteration = 0;
  kernels::RasterScene scene;  // channels 1-4 (the ego box and speed plane are not stored)
  float speed = 0;             // m/s, the speed channel's source
  std::vector<scene::Pose> expert;               // T rear-axle poses, ego frame at t0
  std::vector<std::vector<AgentBox>> agents;     // T steps: agents' boxes in view
};

// Whether 8 s of log follow the iteration (near a log's end they may not).
bool has_training_future(const scene::Scenario& scenario, int iteration);

// The expert's T future rear-axle poses after `iteration`, in its ego frame then
// (requires has_training_future).
std::vector<scene::Pose> expert_future(const scene::Scenario& scenario, int iteration);

// The frame at `iteration` of the scenario (its future reaches into scenario.future).
// Throws std::invalid_argument when fewer than 8 s of log follow the iteration.
TrainingFrame make_training_frame(const scene::Map& map, const scene::Scenario& scenario, int iteration);

// A perturbation of the ego pose at t0, in the ego frame: x forward, y left, heading.
struct Perturbation {
  double x = 0, y = 0, heading = 0;
};
struct PerturbationRange {
  double x_min = 0.0, x_max = 1.0, y_max = 1.0, heading_max = 0.25;  // paper §4
};
Perturbation draw_perturbation(std::mt19937_64& rng, const PerturbationRange& range = {});

// The expert's recovery from the perturbed pose: in the original frame, starting at the
// perturbed pose, ending exactly on the expert's last pose; longitudinally the offset
// decays with a quintic smoothstep over the horizon, laterally a cubic in arc length
// takes the offset and the heading error back to the expert's path within kRecoveryS
// of driving at the expert's mean speed (at least kMinPerturbPathM). Returns nothing when
// the expert moves less than kMinPerturbPathM (a car that barely moves cannot steer back)
// or the result breaks the solver's kinematic bounds.
inline constexpr double kMinPerturbPathM = 10.0;
inline constexpr double kRecoveryS = 4.0;
std::optional<std::vector<scene::Pose>> recovery_trajectory(const std::vector<scene::Pose>& expert, const Perturbation& p,
                                                            const solver::Bounds& bounds = {});

// The frame seen from the perturbed ego pose: primitives and agent boxes moved into its
// frame, the expert replaced by the recovery (in the new frame). Returns nothing when
// recovery_trajectory does.
std::optional<TrainingFrame> perturb(const TrainingFrame& f, const Perturbation& p, const solver::Bounds& bounds = {});

// Network input and targets of one frame, as flat float arrays (NCHW without N).
struct TrainingSample {
  std::vector<float> raster;      // [6, 224, 224]
  std::vector<float> trajectory;  // [T, 3]: x, y, heading
  std::vector<float> heatmap;     // [T, 448, 448]: Gaussian around each expert position, peak 1
  std::vector<float> occupancy;   // [T, 224, 224]: agents' footprints per step, 0/1
};

// Builds the sample on the CPU raster kernel (buffers reused through the builder).
class SampleBuilder {
 public:
  SampleBuilder();
  void build(const TrainingFrame& f, TrainingSample& out);
  // The input raster alone ([6, 224, 224], as in build), without the targets.
  void build_input(const TrainingFrame& f, std::vector<float>& raster);

 private:
  ops::RasterOp raster_;
  kernels::RasterScene scene_;
  Tensor tensor_;
};

// Writes a Gaussian of sigma (metres) around `p` (ego frame) into plane [rows * cols] of
// the grid, max-combined; the pixel containing p gets exactly 1 (CenterNet's positive).
void splat_gaussian(const kernels::GridSpec& grid, scene::Point p, double sigma_m, float* plane);

}  // namespace hoplan::features
