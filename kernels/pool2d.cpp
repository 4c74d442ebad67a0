#include "kernels/pool2d.h"

#include <algorithm>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "kernels/detail/simd.h"
#include "kernels/detail/parallel.h"

namespace hoplan::kernels {
namespace {

// out[x] = max over rows [y0, y1) of plane[row][x] (max is exact: any order gives the same).
HOPLAN_SIMD_CLONES
void column_max(const float* plane, int w, int y0, int y1, float* out) {
  for (int x = 0; x < w; ++x) out[x] = -std::numeric_limits<float>::infinity();
  for (int yy = y0; yy < y1; ++yy) {
    const float* row = plane + static_cast<std::size_t>(yy) * w;
    for (int x = 0; x < w; ++x) out[x] = std::max(out[x], row[x]);
  }
}

}  // namespace

std::array<int, 4> max_pool2d_output_shape(const std::array<int, 4>& in, const Pool2dParams& p) {
  if (p.kernel < 1 || p.stride < 1 || p.pad < 0 || 2 * p.pad > p.kernel) {
    throw std::invalid_argument("max_pool2d: need kernel, stride >= 1 and 0 <= pad <= kernel / 2");
  }
  const int ho = (in[2] + 2 * p.pad - p.kernel) / p.stride + 1, wo = (in[3] + 2 * p.pad - p.kernel) / p.stride + 1;
  if (ho < 1 || wo < 1) throw std::invalid_argument("max_pool2d: the window does not fit the padded input");
  return {in[0], in[1], ho, wo};
}

void max_pool2d_cpu(ConstTensorViewF in, const Pool2dParams& p, TensorViewF out, int threads,
                    std::vector<float>* scratch) {
  if (out.shape != max_pool2d_output_shape(in.shape, p)) throw std::invalid_argument("max_pool2d: wrong output shape");
  // Planes in contiguous ranges (4 per thread), each range with its own row buffer.
  const int planes = in.n() * in.c();
  if (threads <= 0) threads = default_threads();
  const int chunks = std::max(1, std::min(4 * threads, planes));  // handed out as threads free up
  const std::size_t per_chunk = static_cast<std::size_t>(in.w());
  std::vector<float> local;
  std::vector<float>& buffer = scratch ? *scratch : local;
  if (buffer.size() < per_chunk * static_cast<std::size_t>(chunks)) buffer.resize(per_chunk * static_cast<std::size_t>(chunks));
  parallel_chunks(chunks, threads, [&](int t) {
    float* rows = buffer.data() + per_chunk * static_cast<std::size_t>(t);
    const int first = static_cast<int>(static_cast<long>(planes) * t / chunks);
    const int last = static_cast<int>(static_cast<long>(planes) * (t + 1) / chunks);
    for (int plane = first; plane < last; ++plane) {
      const float* src = in.data + static_cast<std::size_t>(plane) * in.h() * in.w();
      float* dst = out.data + static_cast<std::size_t>(plane) * out.h() * out.w();
      // Separable: the window's rows reduced column by column (contiguous, vectorised),
      // then the window's columns of that one row.
      for (int y = 0; y < out.h(); ++y) {
        const int y0 = std::max(0, y * p.stride - p.pad), y1 = std::min(in.h(), y * p.stride - p.pad + p.kernel);
        column_max(src, in.w(), y0, y1, rows);
        for (int x = 0; x < out.w(); ++x) {
          const int x0 = std::max(0, x * p.stride - p.pad), x1 = std::min(in.w(), x * p.stride - p.pad + p.kernel);
          float m = -std::numeric_limits<float>::infinity();
          for (int xx = x0; xx < x1; ++xx) m = std::max(m, rows[xx]);
          dst[static_cast<std::size_t>(y) * out.w() + x] = m;
        }
      }
    }
  });
}

void global_avg_pool_cpu(ConstTensorViewF in, TensorViewF out) {
  if (out.shape != std::array<int, 4>{in.n(), in.c(), 1, 1}) throw std::invalid_argument("global_avg_pool: out must be [N, C, 1, 1]");
  const std::size_t plane = static_cast<std::size_t>(in.h()) * in.w();
  for (int i = 0; i < in.n() * in.c(); ++i) {
    double s = 0.0;
    const float* src = in.data + static_cast<std::size_t>(i) * plane;
    for (std::size_t j = 0; j < plane; ++j) s += src[j];
    out.data[i] = static_cast<float>(s / static_cast<double>(plane));
  }
}

}  // namespace hoplan::kernels
