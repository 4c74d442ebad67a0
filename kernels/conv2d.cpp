#include "kernels/conv2d.h"

#include <algorithm>
#include <string>

#include "kernels/detail/gemm.h"
#include "kernels/parallel.h"

namespace hoplan::kernels {
namespace {

std::string dims(const std::array<int, 4>& s) {
  return "[" + std::to_string(s[0]) + ", " + std::to_string(s[1]) + ", " + std::to_string(s[2]) + ", " +
         std::to_string(s[3]) + "]";
}

constexpr int kMinRowsPerThread = 16;  // output channels worth a thread of their own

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

// bias + residual + relu over one output plane (or block of it).
void epilogue(float* o, std::size_t n, float b, const float* res, bool relu) {
  if (res) {
    for (std::size_t i = 0; i < n; ++i) o[i] += b + res[i];
  } else if (b != 0.0f) {
    for (std::size_t i = 0; i < n; ++i) o[i] += b;
  }
  if (relu) {
    for (std::size_t i = 0; i < n; ++i) o[i] = std::max(o[i], 0.0f);
  }
}

}  // namespace

std::array<int, 4> conv2d_output_shape(const std::array<int, 4>& in, const std::array<int, 4>& w, const Conv2dParams& p) {
  auto fail = [&](const std::string& why) -> std::array<int, 4> {
    throw std::invalid_argument("conv2d: " + why + " (input " + dims(in) + ", weight " + dims(w) + ")");
  };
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
          out.at(n, co, y, x) = static_cast<float>(p.relu ? std::max(acc, 0.0) : acc);
        }
      }
    }
  }
}

void conv2d_cpu(ConstTensorViewF in, ConstTensorViewF weight, std::span<const float> bias,
                const ConstTensorViewF* residual, const Conv2dParams& p, TensorViewF out, Conv2dScratch& scratch,
                int threads) {
  check_all(in, weight, bias, residual, p, out);
  const int kh = weight.h(), kw = weight.w();
  const int cg_in = weight.c(), cg_out = weight.n() / p.groups;
  const int h = in.h(), w = in.w(), ho = out.h(), wo = out.w();
  const int k = cg_in * kh * kw;
  const int cols = ho * wo;
  const bool pointwise = kh == 1 && kw == 1 && p.stride_h == 1 && p.stride_w == 1 && p.pad_h == 0 && p.pad_w == 0;
  if (threads <= 0) threads = default_threads();

  // im2col of group g of image n for output columns [c0, c1): row (ci, i, j), column
  // y * wo + x. Disjoint column ranges may be filled concurrently.
  auto im2col = [&](const float* src, int c0, int c1, float* col) {
    for (int ci = 0; ci < cg_in; ++ci) {
      const float* plane = src + static_cast<std::size_t>(ci) * h * w;
      for (int i = 0; i < kh; ++i) {
        for (int j = 0; j < kw; ++j) {
          float* row = col + (static_cast<std::size_t>(ci) * kh * kw + i * kw + j) * cols;
          for (int q = c0; q < c1; ++q) {
            const int y = q / wo, x = q % wo;
            const int yy = y * p.stride_h - p.pad_h + i * p.dilation_h;
            const int xx = x * p.stride_w - p.pad_w + j * p.dilation_w;
            row[q] = (yy >= 0 && yy < h && xx >= 0 && xx < w) ? plane[static_cast<std::size_t>(yy) * w + xx] : 0.0f;
          }
        }
      }
    }
  };
  auto source = [&](int n, int g) {
    return in.data + (static_cast<std::size_t>(n) * in.c() + static_cast<std::size_t>(g) * cg_in) * h * w;
  };
  // Output channels [m0, m1) x columns [c0, c1) of group g: GEMM, then the epilogue.
  auto block = [&](int n, int g, const float* colmat, int m0, int m1, int c0, int c1) {
    float* dst = out.data + (static_cast<std::size_t>(n) * out.c() + static_cast<std::size_t>(g) * cg_out) * cols;
    const float* wg = weight.data + (static_cast<std::size_t>(g) * cg_out + m0) * k;
    gemm(m1 - m0, c1 - c0, k, wg, k, colmat + c0, cols, dst + static_cast<std::size_t>(m0) * cols + c0, cols);
    for (int co = m0; co < m1; ++co) {
      const int oc = g * cg_out + co;
      const float b = bias.empty() ? 0.0f : bias[static_cast<std::size_t>(oc)];
      const float* res = residual ? residual->data + (static_cast<std::size_t>(n) * out.c() + oc) * cols + c0 : nullptr;
      epilogue(dst + static_cast<std::size_t>(co) * cols + c0, static_cast<std::size_t>(c1 - c0), b, res, p.relu);
    }
  };

  const std::size_t col_size = pointwise ? 0 : static_cast<std::size_t>(k) * cols;
  if (p.groups >= threads && threads > 1) {
    // Many groups (depthwise and the like): threads over groups, a buffer each.
    scratch.columns.resize(col_size * static_cast<std::size_t>(threads));
    for (int n = 0; n < in.n(); ++n) {
      parallel_for(threads, threads, [&](int t) {
        float* col = scratch.columns.data() + col_size * static_cast<std::size_t>(t);
        const int g0 = static_cast<int>(static_cast<long>(p.groups) * t / threads);
        const int g1 = static_cast<int>(static_cast<long>(p.groups) * (t + 1) / threads);
        for (int g = g0; g < g1; ++g) {
          if (!pointwise) im2col(source(n, g), 0, cols, col);
          block(n, g, pointwise ? source(n, g) : col, 0, cg_out, 0, cols);
        }
      });
    }
    return;
  }
  // Few groups: threads over output columns when there are many, else over output
  // channels (the small late layers); im2col first, split by columns.
  scratch.columns.resize(col_size);
  const bool by_columns = cols >= 64 * threads || cg_out < 2 * kMinRowsPerThread;
  for (int n = 0; n < in.n(); ++n) {
    for (int g = 0; g < p.groups; ++g) {
      const float* colmat = pointwise ? source(n, g) : scratch.columns.data();
      const int col_chunks = std::max(1, std::min(threads, (cols + 63) / 64));
      if (!pointwise) {
        parallel_for(col_chunks, col_chunks, [&](int c) {
          im2col(source(n, g), static_cast<int>(static_cast<long>(cols) * c / col_chunks),
                 static_cast<int>(static_cast<long>(cols) * (c + 1) / col_chunks), scratch.columns.data());
        });
      }
      if (by_columns) {
        parallel_for(col_chunks, col_chunks, [&](int c) {
          const int c0 = static_cast<int>(static_cast<long>(cols) * c / col_chunks);
          const int c1 = static_cast<int>(static_cast<long>(cols) * (c + 1) / col_chunks);
          if (c1 > c0) block(n, g, colmat, 0, cg_out, c0, c1);
        });
      } else {
        const int row_chunks = std::max(1, std::min(threads, cg_out / kMinRowsPerThread));
        parallel_for(row_chunks, row_chunks, [&](int c) {
          const int m0 = static_cast<int>(static_cast<long>(cg_out) * c / row_chunks);
          const int m1 = static_cast<int>(static_cast<long>(cg_out) * (c + 1) / row_chunks);
          if (m1 > m0) block(n, g, colmat, m0, m1, 0, cols);
        });
      }
    }
  }
}

}  // namespace hoplan::kernels
