#pragma once
// x2 upsampling, PyTorch semantics (F.interpolate(scale_factor=2)).
//   nearest:  out[y, x] = in[y / 2, x / 2]
//   bilinear (align_corners=False): source coordinate s = (d + 0.5) / 2 - 0.5, clamped
//            below at 0; i0 = floor(s), i1 = min(i0 + 1, size - 1), weight s - i0.
#include <vector>

#include "kernels/tensor_view.h"

namespace hoplan::kernels {

enum class UpsampleMode { Nearest = 0, Bilinear = 1 };

// The bilinear taps of output coordinate d along an axis of `size` source samples: i0,
// i1 and the weight f of i1 (at scale 2: 0.25 / 0.75, 0 at the clamped borders, exact).
// Output = a + f (b - a) per axis, rows first then columns.
void upsample2x_taps(int d, int size, int& i0, int& i1, float& f);

// Row yy of the bilinear upsample2x of one [h, w] plane into out[0, 2w): the arithmetic
// of upsample2x_cpu to the bit, for kernels that take upsampled rows as they need them
// (conv2d_upsampled_cpu). `across`: 4w floats of scratch.
void upsample2x_bilinear_row(const float* plane, int h, int w, int yy, float* across, float* out);

// out [N, C, 2H, 2W]. `scratch` (optional) is reused between calls: none allocated once warm.
void upsample2x_cpu(ConstTensorViewF in, UpsampleMode mode, TensorViewF out, int threads = 0,
                    std::vector<float>* scratch = nullptr);

}  // namespace hoplan::kernels
