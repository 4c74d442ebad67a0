#pragma once
// The shared CPU-vs-GPU equivalence harness: seeded random inputs, shape sweeps, and a
// comparison with an abs-or-rel tolerance that reports the worst element and its index.
//
// An element passes when |gpu - cpu| <= abs_tol  OR  |gpu - cpu| <= rel_tol * |cpu|
// (ncnn's rule). Exact kernels use abs_tol = rel_tol = 0. NaN anywhere fails.
#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "host/tensor/tensor.h"

namespace hoplan::testing {

struct Tolerance {
  double abs_tol = 0.0;
  double rel_tol = 0.0;
  static Tolerance exact() { return {0.0, 0.0}; }
};

struct Mismatch {
  std::size_t count = 0;          // elements over tolerance
  std::size_t worst_index = 0;
  Shape worst_at{0, 0, 0, 0};     // NCHW coordinates of the worst element
  double worst_error = 0.0;       // |gpu - cpu|
  double cpu_value = 0.0, gpu_value = 0.0;
  double max_abs_error = 0.0;
};

inline Shape unravel(const Shape& s, std::size_t i) {
  Shape at{};
  for (int d = 3; d >= 0; --d) {
    at[d] = static_cast<int>(i % static_cast<std::size_t>(s[d]));
    i /= static_cast<std::size_t>(s[d]);
  }
  return at;
}

inline Mismatch compare(const Tensor& cpu, const Tensor& gpu, Tolerance tol) {
  Mismatch m;
  double worst_excess = -1.0;
  for (std::size_t i = 0; i < cpu.size(); ++i) {
    const double a = cpu.data()[i], b = gpu.data()[i];
    const double err = std::abs(a - b);
    const bool nan = std::isnan(a) || std::isnan(b);
    const bool ok = !nan && (err <= tol.abs_tol || err <= tol.rel_tol * std::abs(a));
    if (!nan) m.max_abs_error = std::max(m.max_abs_error, err);
    const double excess = nan ? 1e300 : err - std::max(tol.abs_tol, tol.rel_tol * std::abs(a));
    if (!ok) ++m.count;
    if (excess > worst_excess) {
      worst_excess = excess;
      m.worst_index = i;
      m.worst_error = nan ? std::numeric_limits<double>::quiet_NaN() : err;
      m.cpu_value = a;
      m.gpu_value = b;
    }
  }
  m.worst_at = unravel(cpu.shape(), m.worst_index);
  return m;
}

// gtest assertion: shapes equal and every element within tolerance.
inline ::testing::AssertionResult equivalent(const Tensor& cpu, const Tensor& gpu, Tolerance tol) {
  if (cpu.shape() != gpu.shape()) {
    return ::testing::AssertionFailure() << "shape " << shape_string(gpu.shape()) << " != " << shape_string(cpu.shape());
  }
  const Mismatch m = compare(cpu, gpu, tol);
  if (m.count == 0) return ::testing::AssertionSuccess() << "max |err| " << m.max_abs_error;
  const Shape& w = m.worst_at;
  return ::testing::AssertionFailure() << m.count << " of " << cpu.size() << " elements outside abs " << tol.abs_tol
                                       << " / rel " << tol.rel_tol << "; worst at [" << w[0] << ", " << w[1] << ", "
                                       << w[2] << ", " << w[3] << "] (flat " << m.worst_index << "): cpu "
                                       << m.cpu_value << " gpu " << m.gpu_value << " |err| " << m.worst_error;
}

// Seeded randomness; the seed is printed by the sweep so a failure can be replayed.
class Random {
 public:
  explicit Random(std::uint32_t seed) : rng_(seed) {}
  double uniform(double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng_); }
  int integer(int a, int b) { return std::uniform_int_distribution<int>(a, b)(rng_); }  // inclusive
  bool chance(double p) { return uniform(0.0, 1.0) < p; }
  std::mt19937& engine() { return rng_; }

 private:
  std::mt19937 rng_;
};

// Runs `body(random, case_index)` for `cases` seeded cases, tagging failures with the seed.
template <typename Body>
void sweep(std::uint32_t base_seed, int cases, Body body) {
  for (int i = 0; i < cases; ++i) {
    const std::uint32_t seed = base_seed + static_cast<std::uint32_t>(i) * 7919u;
    SCOPED_TRACE("case " + std::to_string(i) + ", seed " + std::to_string(seed));
    Random r(seed);
    body(r, i);
    if (::testing::Test::HasFatalFailure()) return;
  }
}

}  // namespace hoplan::testing
