#pragma once
// The post-solver's picture, as in the paper's figures: heatmap points red, collision
// points yellow, the initial trajectory grey, the final trajectory as green dots.
// Forward (+x) is up, left (+y) is left, like the raster. Drawn with the raster kernel.
#include "host/report/png.h"
#include "host/solver/post_solver.h"

namespace hoplan::report {

RgbImage solver_picture(const solver::Problem& p, const solver::Result& r, int max_side_px = 900);

}  // namespace hoplan::report
