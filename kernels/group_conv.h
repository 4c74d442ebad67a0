#pragma once
// Step 3 of the collision map: the per-timestep group convolution (groups = T),
//   out[t](y, x) = sum_{i, j} k[t](i, j) * in[t](y + i - R, x + j - R),   R = (K - 1) / 2
// a cross-correlation (the kernel placed at each pixel), zero padding, same-size output.
// With footprint kernels (kernels/footprint.h), out[t] is the fraction of the ego
// footprint at (pixel, psi_t) that overlaps in[t].
#include <memory>

#include "kernels/scratch.h"
#include "kernels/tensor_view.h"

namespace hoplan::kernels {

// The spec, term by term (double accumulation). Slow; the tests' oracle.
// in [1, T, H, W], k [1, T, K, K] (K odd), out [1, T, H, W].
void group_conv_direct_cpu(ConstTensorViewF in, ConstTensorViewF k, TensorViewF out);

// The CPU kernel's working buffers (per thread's chunk of timesteps: the kernel's
// decomposition, the padded rows and their prefix sums), owned by the caller and reused
// between calls: once they have grown to a shape, a call at that shape allocates nothing.
struct GroupConvBuffers;
using GroupConvScratch = KernelScratch<GroupConvBuffers>;

// The CPU kernel. Each kernel row is split into its longest run of equal weights and
// the remaining taps: a run costs two lookups in the input row's prefix sums whatever
// its length, so a footprint kernel (flat interior, anti-aliased rim) costs about
// 2K + rim taps per pixel instead of K^2. Exact in real arithmetic; in float the
// prefix sums add an error of about 1e-7 * row length * max|in| * |weight| per row.
// Vectorised (AVX-512 / AVX2 chosen at run time), `threads` over timesteps (0 = all cores).
// Without `scratch`, the buffers are allocated for this call.
void group_conv_cpu(ConstTensorViewF in, ConstTensorViewF k, TensorViewF out, int threads = 0,
                    GroupConvScratch* scratch = nullptr);

}  // namespace hoplan::kernels
