#include "kernels/upsample2x.h"

#include <algorithm>
#include <stdexcept>
#include <vector>

#include "kernels/parallel.h"

namespace hoplan::kernels {

void upsample2x_cpu(ConstTensorViewF in, UpsampleMode mode, TensorViewF out, int threads) {
  if (out.shape != std::array<int, 4>{in.n(), in.c(), 2 * in.h(), 2 * in.w()}) {
    throw std::invalid_argument("upsample2x: out must be [N, C, 2H, 2W]");
  }
  const int h = in.h(), w = in.w();
  // Per output coordinate: the two source indices and the weight of the second. With
  // scale 2 the weights are 0.25 / 0.75 (0 at the clamped borders), exact in float.
  auto taps = [](int d, int size, int& i0, int& i1, float& f) {
    const float s = std::max(0.0f, (static_cast<float>(d) + 0.5f) * 0.5f - 0.5f);
    i0 = static_cast<int>(s);
    i1 = std::min(i0 + 1, size - 1);
    f = s - static_cast<float>(i0);
  };
  // Column taps are the same for every row and plane: computed once.
  std::vector<int> cx0(static_cast<std::size_t>(2 * w)), cx1(cx0.size());
  std::vector<float> cfx(cx0.size());
  for (int x = 0; x < 2 * w; ++x) taps(x, w, cx0[static_cast<std::size_t>(x)], cx1[static_cast<std::size_t>(x)], cfx[static_cast<std::size_t>(x)]);
  parallel_for(in.n() * in.c(), threads, [&](int plane) {
    const float* src = in.data + static_cast<std::size_t>(plane) * h * w;
    float* dst = out.data + static_cast<std::size_t>(plane) * 4 * h * w;
    for (int y = 0; y < 2 * h; ++y) {
      float* row = dst + static_cast<std::size_t>(y) * 2 * w;
      if (mode == UpsampleMode::Nearest) {
        const float* s = src + static_cast<std::size_t>(y / 2) * w;
        for (int x = 0; x < 2 * w; ++x) row[x] = s[x / 2];
        continue;
      }
      int y0, y1;
      float fy;
      taps(y, h, y0, y1, fy);
      const float* r0 = src + static_cast<std::size_t>(y0) * w;
      const float* r1 = src + static_cast<std::size_t>(y1) * w;
      for (int x = 0; x < 2 * w; ++x) {
        const int x0 = cx0[static_cast<std::size_t>(x)], x1 = cx1[static_cast<std::size_t>(x)];
        const float fx = cfx[static_cast<std::size_t>(x)];
        const float top = r0[x0] + fx * (r0[x1] - r0[x0]);
        const float bottom = r1[x0] + fx * (r1[x1] - r1[x0]);
        row[x] = top + fy * (bottom - top);
      }
    }
  });
}

}  // namespace hoplan::kernels
