#include "kernels/conv2d.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "kernels/detail/conv2d_algorithms.h"
#include "kernels/detail/parallel.h"
#include "kernels/upsample2x.h"

namespace hoplan::kernels {
namespace {

using detail::has_direct_form;
using detail::kMinPackedRows;

std::string dims(const std::array<int, 4>& s) {
  return "[" + std::to_string(s[0]) + ", " + std::to_string(s[1]) + ", " + std::to_string(s[2]) + ", " +
         std::to_string(s[3]) + "]";
}

void check_all(ConstTensorViewF in, ConstTensorViewF weight, std::span<const float> bias,
               const ConstTensorViewF* residual, const Conv2dParams& p, TensorViewF out) {
  const auto want = conv2d_output_shape(in.shape, weight.shape, p);
  if (out.shape != want) throw std::invalid_argument("conv2d: out is " + dims(out.shape) + ", expected " + dims(want));
  if (!bias.empty() && static_cast<int>(bias.size()) != weight.n()) {
    throw std::invalid_argument("conv2d: bias has " + std::to_string(bias.size()) + " values for " +
                                std::to_string(weight.n()) + " output channels");
  }
  if (residual && residual->shape != want) {
    throw std::invalid_argument("conv2d: residual is " + dims(residual->shape) + ", expected " + dims(want));
  }
}

}  // namespace

std::array<int, 4> conv2d_output_shape(const std::array<int, 4>& in, const std::array<int, 4>& w, const Conv2dParams& p) {
  auto fail = [&](const std::string& why) -> std::array<int, 4> {
    throw std::invalid_argument("conv2d: " + why + " (input " + dims(in) + ", weight " + dims(w) + ")");
  };
  if (p.relu && p.sigmoid) return fail("relu and sigmoid are both set");
  if (p.groups < 1 || p.stride_h < 1 || p.stride_w < 1 || p.dilation_h < 1 || p.dilation_w < 1 || p.pad_h < 0 ||
      p.pad_w < 0) {
    return fail("groups, strides and dilations must be >= 1 and padding >= 0");
  }
  if (in[1] % p.groups != 0 || w[0] % p.groups != 0) return fail("channels are not divisible by groups " + std::to_string(p.groups));
  if (w[1] != in[1] / p.groups) {
    return fail("weight has " + std::to_string(w[1]) + " input channels per group, input gives " +
                std::to_string(in[1] / p.groups));
  }
  const int ho = (in[2] + 2 * p.pad_h - p.dilation_h * (w[2] - 1) - 1) / p.stride_h + 1;
  const int wo = (in[3] + 2 * p.pad_w - p.dilation_w * (w[3] - 1) - 1) / p.stride_w + 1;
  if (w[2] < 1 || w[3] < 1 || ho < 1 || wo < 1) return fail("the kernel does not fit the padded input");
  return {in[0], w[0], ho, wo};
}

void conv2d_reference_cpu(ConstTensorViewF in, ConstTensorViewF weight, std::span<const float> bias,
                          const ConstTensorViewF* residual, const Conv2dParams& p, TensorViewF out) {
  check_all(in, weight, bias, residual, p, out);
  const int cg_in = weight.c(), cg_out = weight.n() / p.groups;
  for (int n = 0; n < out.n(); ++n) {
    for (int co = 0; co < out.c(); ++co) {
      const int g = co / cg_out;
      for (int y = 0; y < out.h(); ++y) {
        for (int x = 0; x < out.w(); ++x) {
          double acc = bias.empty() ? 0.0 : bias[static_cast<std::size_t>(co)];
          for (int ci = 0; ci < cg_in; ++ci) {
            for (int i = 0; i < weight.h(); ++i) {
              const int yy = y * p.stride_h - p.pad_h + i * p.dilation_h;
              if (yy < 0 || yy >= in.h()) continue;
              for (int j = 0; j < weight.w(); ++j) {
                const int xx = x * p.stride_w - p.pad_w + j * p.dilation_w;
                if (xx < 0 || xx >= in.w()) continue;
                acc += static_cast<double>(weight.at(co, ci, i, j)) * in.at(n, g * cg_in + ci, yy, xx);
              }
            }
          }
          if (residual) acc += residual->at(n, co, y, x);
          if (p.relu) acc = std::max(acc, 0.0);
          if (p.sigmoid) acc = 1.0 / (1.0 + std::exp(-acc));
          out.at(n, co, y, x) = static_cast<float>(acc);
        }
      }
    }
  }
}

namespace {

void pack_weights_into(ConstTensorViewF weight, const Conv2dParams& p, Conv2dPackedWeights& out) {
  out.shape = weight.shape;
  out.groups = p.groups;
  out.per_group.resize(static_cast<std::size_t>(p.groups));
  out.direct_per_group.resize(has_direct_form(weight.shape, p) ? static_cast<std::size_t>(p.groups) : 0);
  const int cg_out = weight.n() / p.groups, k = weight.c() * weight.h() * weight.w();
  for (int g = 0; g < p.groups; ++g) {
    const float* wg = weight.data + static_cast<std::size_t>(g) * cg_out * k;
    detail::pack_a(wg, cg_out, k, k, out.per_group[static_cast<std::size_t>(g)]);
    if (!out.direct_per_group.empty()) detail::pack_direct_a(wg, cg_out, k, k, out.direct_per_group[static_cast<std::size_t>(g)]);
  }
  out.winograd = detail::has_winograd_form(weight.shape, p) ? std::make_shared<detail::WinogradForms>() : nullptr;
}

// The caller's packed weights, checked against the weight and parameters, or the
// weight packed into `scratch`.
const Conv2dPackedWeights& given_or_packed(const Conv2dPackedWeights* given, ConstTensorViewF weight,
                                           const Conv2dParams& p, Conv2dPackedWeights& scratch) {
  if (!given) {
    pack_weights_into(weight, p, scratch);
    return scratch;
  }
  if (given->shape != weight.shape || given->groups != p.groups ||
      given->direct_per_group.empty() == has_direct_form(weight.shape, p) ||
      !given->winograd == detail::has_winograd_form(weight.shape, p)) {
    throw std::invalid_argument("conv2d: packed weights are " + dims(given->shape) + " in " +
                                std::to_string(given->groups) + " groups for other parameters, the weight is " +
                                dims(weight.shape) + " in " + std::to_string(p.groups));
  }
  return *given;
}

}  // namespace

Conv2dPackedWeights conv2d_pack_weights(ConstTensorViewF weight, const Conv2dParams& p) {
  if (p.groups < 1 || weight.n() % p.groups != 0) {
    throw std::invalid_argument("conv2d_pack_weights: " + std::to_string(weight.n()) +
                                " output channels are not divisible by groups " + std::to_string(p.groups));
  }
  Conv2dPackedWeights packed;
  pack_weights_into(weight, p, packed);
  return packed;
}

void conv2d_cpu(ConstTensorViewF in, ConstTensorViewF weight, std::span<const float> bias,
                const ConstTensorViewF* residual, const Conv2dParams& p, TensorViewF out, Conv2dScratch& scratch,
                int threads, const Conv2dPackedWeights* packed) {
  check_all(in, weight, bias, residual, p, out);
  if (threads <= 0) threads = default_threads();
  if (weight.n() / p.groups < kMinPackedRows) {
    detail::conv2d_small_groups(in, weight, bias, residual, p, out, scratch, threads);
    return;
  }
  const bool direct = has_direct_form(weight.shape, p) && out.w() >= detail::kDirectNr;
  packed = &given_or_packed(packed, weight, p, scratch.packed);
  const bool pointwise = weight.h() == 1 && weight.w() == 1 && p.stride_h == 1 && p.stride_w == 1 && p.pad_h == 0 &&
                         p.pad_w == 0;
  const int winograd = detail::winograd_allowed() && packed->winograd ? detail::winograd_tile(out.h(), out.w(), out.c()) : 0;
  if (winograd) detail::conv2d_winograd(in, weight, *packed, bias, residual, p, out, scratch, threads, winograd);
  else if (direct) detail::conv2d_direct(in, *packed, bias, residual, p, out, scratch, threads);
  else if (pointwise) detail::conv2d_pointwise(in, *packed, bias, residual, p, out, scratch, threads);
  else detail::conv2d_phase_grid(in, *packed, bias, residual, p, out, scratch, threads);
}

namespace {

// The 1x1 tail's parameters as a convolution: only its activation is the caller's.
Conv2dParams tail_params(const Conv2dTail* tail) {
  return {1, 1, 0, 0, 1, 1, 1, tail ? tail->params.relu : false, tail ? tail->params.sigmoid : false};
}

// The tail must be 1x1 over the first convolution's `mid` channels and give `out`.
void check_tail_shape(const char* op, const std::array<int, 4>& mid, const Conv2dTail& tail, ConstTensorViewF out) {
  const std::array<int, 4> want = conv2d_output_shape(mid, tail.weight.shape, tail_params(&tail));
  if (tail.weight.h() != 1 || tail.weight.w() != 1 || out.shape != want) {
    throw std::invalid_argument(std::string(op) + ": the tail must be 1x1 over " + std::to_string(mid[1]) +
                                " channels and out " + dims(want) + ", got weight " + dims(tail.weight.shape) +
                                " and out " + dims(out.shape));
  }
}

// The tail as the direct kernel runs it on each tile (its arguments checked, its weights
// packed unless the caller's are given).
detail::DirectTail direct_tail(const std::array<int, 4>& mid, const Conv2dTail& tail, TensorViewF out, Conv2dTailScratch& scratch) {
  const Conv2dParams tp = tail_params(&tail);
  check_all(TensorViewF{nullptr, mid}, tail.weight, tail.bias, nullptr, tp, out);
  const Conv2dPackedWeights& packed = given_or_packed(tail.packed, tail.weight, tp, scratch.second.packed);
  return {&packed.direct_per_group[0], tail.bias, tp.relu, tp.sigmoid, out.c()};
}

}  // namespace

void conv2d_with_tail_cpu(ConstTensorViewF in, ConstTensorViewF weight, std::span<const float> bias,
                          const Conv2dParams& p, const Conv2dTail& tail, TensorViewF out, Conv2dTailScratch& scratch,
                          int threads, const Conv2dPackedWeights* packed) {
  const std::array<int, 4> mid = conv2d_output_shape(in.shape, weight.shape, p);
  check_tail_shape("conv2d_with_tail", mid, tail, out);
  if (threads <= 0) threads = default_threads();
  const Conv2dParams tp = tail_params(&tail);
  const bool fused = p.groups == 1 && has_direct_form(weight.shape, p) && has_direct_form(tail.weight.shape, tp) &&
                     mid[3] >= detail::kDirectNr;
  if (!fused) {
    scratch.intermediate.resize(static_cast<std::size_t>(mid[0]) * mid[1] * mid[2] * mid[3]);
    const TensorViewF first{scratch.intermediate.data(), mid};
    conv2d_cpu(in, weight, bias, nullptr, p, first, scratch.first, threads, packed);
    conv2d_cpu(first, tail.weight, tail.bias, nullptr, tp, out, scratch.second, threads, tail.packed);
    return;
  }
  check_all(in, weight, bias, nullptr, p, TensorViewF{nullptr, mid});
  const detail::DirectTail dt = direct_tail(mid, tail, out, scratch);
  packed = &given_or_packed(packed, weight, p, scratch.first.packed);
  detail::conv2d_direct(in, *packed, bias, nullptr, p, out, scratch.first, threads, &dt);
}

void conv2d_upsampled_cpu(ConstTensorViewF in, ConstTensorViewF weight, std::span<const float> bias,
                          const Conv2dParams& p, const Conv2dTail* tail, TensorViewF out, Conv2dTailScratch& scratch,
                          int threads, const Conv2dPackedWeights* packed) {
  const std::array<int, 4> up{in.n(), in.c(), 2 * in.h(), 2 * in.w()};
  const std::array<int, 4> mid = conv2d_output_shape(up, weight.shape, p);
  if (threads <= 0) threads = default_threads();
  const bool fused = p.groups == 1 && has_direct_form(weight.shape, p) && mid[3] >= detail::kDirectNr &&
                     (weight.h() - 1) * p.dilation_h + 1 <= detail::kMaxWindowRing &&
                     (!tail || has_direct_form(tail->weight.shape, tail_params(tail)));
  if (!fused) {
    scratch.upsampled.resize(static_cast<std::size_t>(up[0]) * up[1] * up[2] * up[3]);
    const TensorViewF upsampled{scratch.upsampled.data(), up};
    upsample2x_cpu(in, UpsampleMode::Bilinear, upsampled, threads, &scratch.upsample_rows);
    if (tail) conv2d_with_tail_cpu(upsampled, weight, bias, p, *tail, out, scratch, threads, packed);
    else conv2d_cpu(upsampled, weight, bias, nullptr, p, out, scratch.first, threads, packed);
    return;
  }
  if (tail) check_tail_shape("conv2d_upsampled", mid, *tail, out);
  check_all(TensorViewF{nullptr, up}, weight, bias, nullptr, p, tail ? TensorViewF{nullptr, mid} : out);
  packed = &given_or_packed(packed, weight, p, scratch.first.packed);
  detail::DirectTail dt{};
  if (tail) dt = direct_tail(mid, *tail, out, scratch);
  detail::conv2d_direct(in, *packed, bias, nullptr, p, out, scratch.first, threads, tail ? &dt : nullptr, true);
}

}  // namespace hoplan::kernels
