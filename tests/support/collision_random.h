#pragma once
// Random inputs for the collision kernels: occupancy-like maps (blobs, sharp edges,
// plateaus that make ties) and kernels (random, footprint-like).
#include "host/tensor/tensor.h"
#include "tests/equivalence/harness.h"

namespace hoplan::testing {

// Values in [0, 1]: a mix of smooth noise, binary blocks and a few exact plateaus.
inline Tensor random_occupancy(Random& r, int steps, int h, int w, bool quantised = false) {
  Tensor t({1, steps, h, w});
  for (int s = 0; s < steps; ++s) {
    const int blocks = r.integer(0, 6);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) t.at(0, s, y, x) = r.chance(0.7) ? 0.0f : static_cast<float>(r.uniform(0, 1));
    for (int b = 0; b < blocks; ++b) {
      const int y0 = r.integer(0, h - 1), x0 = r.integer(0, w - 1);
      const int y1 = std::min(h, y0 + r.integer(1, h)), x1 = std::min(w, x0 + r.integer(1, w));
      const float v = r.chance(0.5) ? 1.0f : static_cast<float>(r.uniform(0, 1));
      for (int y = y0; y < y1; ++y)
        for (int x = x0; x < x1; ++x) t.at(0, s, y, x) = v;
    }
    if (quantised) {
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) t.at(0, s, y, x) = std::round(t.at(0, s, y, x) * 8.0f) / 8.0f;
    }
  }
  return t;
}

// Kernels [1, T, K, K] with non-negative weights summing to 1: flat runs and noise.
inline Tensor random_kernels(Random& r, int steps, int k) {
  Tensor t({1, steps, k, k});
  for (int s = 0; s < steps; ++s) {
    double sum = 0;
    for (int i = 0; i < k; ++i) {
      const int a = r.integer(0, k - 1), b = r.integer(a, k - 1);
      for (int j = 0; j < k; ++j) {
        float v = (j >= a && j <= b) ? 0.5f : (r.chance(0.3) ? static_cast<float>(r.uniform(0, 1)) : 0.0f);
        t.at(0, s, i, j) = v;
        sum += v;
      }
    }
    if (sum > 0)
      for (int i = 0; i < k; ++i)
        for (int j = 0; j < k; ++j) t.at(0, s, i, j) = static_cast<float>(t.at(0, s, i, j) / sum);
  }
  return t;
}

}  // namespace hoplan::testing
