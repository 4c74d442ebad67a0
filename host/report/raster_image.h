#pragma once
// Pictures of a 6-channel raster: a colour composite (2x) beside the six channels.
#include "host/report/png.h"
#include "host/tensor/tensor.h"

namespace hoplan::report {

// Composite colours: road grey, route blue, baselines white, agents orange, ego green;
// the speed channel is shown only in its own panel. Panels are grey-scale, value 1 = white.
RgbImage raster_picture(const Tensor& raster);

}  // namespace hoplan::report
