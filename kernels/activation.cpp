#include "kernels/activation.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>

#include "kernels/detail/simd.h"

namespace hoplan::kernels {
namespace {

using detail::i16;
using detail::load16;
using detail::store16;
using detail::v16;

// exp(x), 16 lanes, no libm call: x = n ln2 + r with |r| <= ln2 / 2 (Cody-Waite split of
// ln2), a degree-6 polynomial for e^r (Cephes expf coefficients, ~1 ULP), scaled by 2^n
// through the exponent bits. Inputs are clamped to [-87, 88] (e^x stays normal).
__attribute__((always_inline)) inline v16 exp16(v16 x) {
  const v16 lo = v16{} - 87.0f, hi = v16{} + 88.0f;
  x = x < lo ? lo : x;
  x = x > hi ? hi : x;
  const v16 y = x * 1.44269504088896341f + 0.5f;
  v16 n = __builtin_convertvector(__builtin_convertvector(y, i16), v16);  // truncation
  n = n > y ? n - 1.0f : n;                                               // -> floor
  const v16 r = (x - n * 0.693359375f) + n * 2.12194440e-4f;
  v16 p = v16{} + 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  p = p * r * r + r + 1.0f;
  const i16 bits = (__builtin_convertvector(n, i16) + 127) << 23;
  v16 scale;
  __builtin_memcpy(&scale, &bits, sizeof scale);
  return p * scale;
}

HOPLAN_SIMD_CLONES
void sigmoid_loop(const float* __restrict in, float* __restrict out, std::size_t n) {
  std::size_t i = 0;
  for (; i + 16 <= n; i += 16) {
    store16(out + i, 1.0f / (1.0f + exp16(-load16(in + i))));
  }
  if (i < n) {  // the tail through a padded block
    float tmp[16] = {};
    for (std::size_t k = i; k < n; ++k) tmp[k - i] = in[k];
    store16(tmp, 1.0f / (1.0f + exp16(-load16(tmp))));
    for (std::size_t k = i; k < n; ++k) out[k] = tmp[k - i];
  }
}

}  // namespace

void sigmoid_cpu(std::span<const float> in, std::span<float> out) {
  if (in.size() != out.size()) throw std::invalid_argument("sigmoid: in and out sizes differ");
  if (in.data() == out.data()) {  // in place: the loop reads each element before writing it
    float* p = out.data();
    for (std::size_t i = 0; i < out.size(); i += 4096) {
      const std::size_t n = std::min<std::size_t>(4096, out.size() - i);
      float tmp[4096];
      for (std::size_t k = 0; k < n; ++k) tmp[k] = p[i + k];
      sigmoid_loop(tmp, p + i, n);
    }
    return;
  }
  sigmoid_loop(in.data(), out.data(), in.size());
}

}  // namespace hoplan::kernels
