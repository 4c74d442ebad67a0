#pragma once
// One step of the hoplan planner as the paper draws it, over the bird's-eye view of the
// collision grid (0.25 m/px; forward up, left left): the drivable area grey, other
// objects (raster channel 1) blue, the ego white; the collision map O^ (max over the
// steps, from the collision threshold up) yellow; the ego heatmap (max over the steps)
// red; tau^ grey; the final plan green.
#include <vector>

#include "host/report/png.h"
#include "host/solver/problem.h"
#include "host/tensor/tensor.h"
#include "kernels/grid.h"

namespace hoplan::report {

struct PlannerStepView {
  const Tensor* raster = nullptr;        // [1, 6, H, W] on raster_grid
  kernels::GridSpec raster_grid;
  const Tensor* non_drivable = nullptr;  // O_nd [1, T, ...] on collision_grid
  const Tensor* overlap = nullptr;       // O^ [1, T, ...] on collision_grid
  kernels::GridSpec collision_grid;
  float collision_threshold = 0.1f;
  const Tensor* heatmap = nullptr;       // [1, T, ...] on heatmap_grid
  kernels::GridSpec heatmap_grid;
  std::vector<solver::State> tau;        // tau^_1..T
  std::vector<solver::State> plan;       // the post-solver's knots 0..T
};

RgbImage planner_step_picture(const PlannerStepView& v, double resolution = 0.25);

}  // namespace hoplan::report
