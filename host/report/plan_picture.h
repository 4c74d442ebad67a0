#pragma once
// A picture of what the network plans on one raster: the raster's colour composite
// (2x, so one pixel is the heatmap's 0.25 m), the heatmap (max over the steps) as a
// yellow glow, each step's heatmap peak as a cyan cross, the trajectory head's plan as
// a magenta line with dots, and, when known, the expert's future as white dots.
#include <optional>
#include <vector>

#include "host/report/png.h"
#include "host/scene/geometry.h"
#include "host/tensor/tensor.h"

namespace hoplan::report {

RgbImage plan_picture(const Tensor& raster, const Tensor& trajectory, const Tensor& heatmap,
                      const std::vector<scene::Pose>& expert = {});

// Each step's heatmap peak (argmax) in metres, ego frame.
std::vector<scene::Point> heatmap_peaks(const Tensor& heatmap);

}  // namespace hoplan::report
