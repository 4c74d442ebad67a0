#include "kernels/upsample2x.h"

#include <algorithm>
#include <stdexcept>
#include <vector>

#include "kernels/detail/simd.h"
#include "kernels/detail/parallel.h"

namespace hoplan::kernels {
namespace {

// One source row to 2w columns. Inside, column 2i is r[i-1] + 0.75 (r[i] - r[i-1]) and
// column 2i+1 is r[i] + 0.25 (r[i+1] - r[i]) (the general taps give exactly these weights
// at scale 2); the two border columns, and rows narrower than 2, go through the taps.
float tap_column(const float* r, int x, int w) {
  int x0, x1;
  float f;
  upsample2x_taps(x, w, x0, x1, f);
  return r[x0] + f * (r[x1] - r[x0]);
}

HOPLAN_SIMD_CLONES
void upsample_row(const float* r, int w, float* out) {
  if (w < 2) {
    for (int x = 0; x < 2 * w; ++x) out[x] = tap_column(r, x, w);
    return;
  }
  out[0] = tap_column(r, 0, w);
  for (int i = 1; i < w; ++i) out[2 * i] = r[i - 1] + 0.75f * (r[i] - r[i - 1]);
  for (int i = 0; i + 1 < w; ++i) out[2 * i + 1] = r[i] + 0.25f * (r[i + 1] - r[i]);
  out[2 * w - 1] = tap_column(r, 2 * w - 1, w);
}

HOPLAN_SIMD_CLONES
void blend_rows(const float* top, const float* bottom, float fy, int n, float* out) {
  for (int x = 0; x < n; ++x) out[x] = top[x] + fy * (bottom[x] - top[x]);
}

}  // namespace

void upsample2x_taps(int d, int size, int& i0, int& i1, float& f) {
  const float s = std::max(0.0f, (static_cast<float>(d) + 0.5f) * 0.5f - 0.5f);
  i0 = static_cast<int>(s);
  i1 = std::min(i0 + 1, size - 1);
  f = s - static_cast<float>(i0);
}

void upsample2x_bilinear_row(const float* plane, int h, int w, int yy, float* across, float* out) {
  int y0, y1;
  float fy;
  upsample2x_taps(yy, h, y0, y1, fy);
  upsample_row(plane + static_cast<std::size_t>(y0) * w, w, across);
  upsample_row(plane + static_cast<std::size_t>(y1) * w, w, across + 2 * w);
  blend_rows(across, across + 2 * w, fy, 2 * w, out);
}

void upsample2x_cpu(ConstTensorViewF in, UpsampleMode mode, TensorViewF out, int threads,
                    std::vector<float>* scratch) {
  if (out.shape != std::array<int, 4>{in.n(), in.c(), 2 * in.h(), 2 * in.w()}) {
    throw std::invalid_argument("upsample2x: out must be [N, C, 2H, 2W]");
  }
  const int h = in.h(), w = in.w();
  // Planes in contiguous ranges (4 per thread), each range with its own row buffer.
  const int planes = in.n() * in.c();
  if (threads <= 0) threads = default_threads();
  const int chunks = std::max(1, std::min(4 * threads, planes));  // handed out as threads free up
  const std::size_t per_chunk = mode == UpsampleMode::Bilinear ? static_cast<std::size_t>(h) * 2 * w : 0;
  std::vector<float> local;
  std::vector<float>& buffer = scratch ? *scratch : local;
  if (buffer.size() < per_chunk * static_cast<std::size_t>(chunks)) buffer.resize(per_chunk * static_cast<std::size_t>(chunks));
  parallel_chunks(chunks, threads, [&](int t) {
    float* across = buffer.data() + per_chunk * static_cast<std::size_t>(t);
    const int first = static_cast<int>(static_cast<long>(planes) * t / chunks);
    const int last = static_cast<int>(static_cast<long>(planes) * (t + 1) / chunks);
    for (int plane = first; plane < last; ++plane) {
      const float* src = in.data + static_cast<std::size_t>(plane) * h * w;
      float* dst = out.data + static_cast<std::size_t>(plane) * 4 * h * w;
      if (mode == UpsampleMode::Nearest) {
        for (int y = 0; y < 2 * h; ++y) {
          float* row = dst + static_cast<std::size_t>(y) * 2 * w;
          const float* s = src + static_cast<std::size_t>(y / 2) * w;
          for (int x = 0; x < 2 * w; ++x) row[x] = s[x / 2];
        }
        continue;
      }
      // Rows first, then columns: the same arithmetic as lerp(lerp(r0), lerp(r1), fy) per
      // output pixel, as contiguous loops.
      for (int y = 0; y < h; ++y) {
        upsample_row(src + static_cast<std::size_t>(y) * w, w, across + static_cast<std::size_t>(y) * 2 * w);
      }
      for (int y = 0; y < 2 * h; ++y) {
        int y0, y1;
        float fy;
        upsample2x_taps(y, h, y0, y1, fy);
        blend_rows(across + static_cast<std::size_t>(y0) * 2 * w, across + static_cast<std::size_t>(y1) * 2 * w, fy,
                   2 * w, dst + static_cast<std::size_t>(y) * 2 * w);
      }
    }
  });
}

}  // namespace hoplan::kernels
