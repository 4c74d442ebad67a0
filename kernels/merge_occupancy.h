#pragma once
// Step 1 of the collision map: the non-drivable occupancy per timestep,
//   O_nd[t] = max(O_agent[t], O_static, 1 - O_drivable)
// The paper's OR, taken as the fuzzy OR max(a, b): it keeps binary maps binary, never
// exceeds 1, counts a pixel that is both a static object and off-road once, and a
// pixel is as blocked as its most certain source (the probabilistic a + b - ab would
// make two 0.5 agents a 0.75 wall). It is also exact on both devices: max and 1 - x
// round identically everywhere, so CPU and GPU agree bit for bit.
#include "kernels/tensor_view.h"

namespace hoplan::kernels {

// agent [1, T, H, W]; static_occupancy and drivable [1, 1, H, W]; out [1, T, H, W].
// Throws std::invalid_argument on mismatched shapes.
void merge_occupancy_cpu(ConstTensorViewF agent, ConstTensorViewF static_occupancy, ConstTensorViewF drivable,
                         TensorViewF out);

}  // namespace hoplan::kernels
