#pragma once
// Channel concatenation (torch.cat(dim=1)): out [N, Ca + Cb, H, W] = [a, b].
#include "kernels/tensor_view.h"

namespace hoplan::kernels {

void concat_channels_cpu(ConstTensorViewF a, ConstTensorViewF b, TensorViewF out);

}  // namespace hoplan::kernels
