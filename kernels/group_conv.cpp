#include "kernels/group_conv.h"

#include <stdexcept>
#include <string>
#include <vector>

#include "kernels/parallel.h"

// Hot loops are compiled for AVX-512, AVX2 and baseline x86-64 and picked at load time.
// No FMA contraction (ISO C++ mode), so every clone rounds the same way.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(__SANITIZE_ADDRESS__)
#define HOPLAN_SIMD_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define HOPLAN_SIMD_CLONES
#endif

namespace hoplan::kernels {
namespace {

void check_shapes(ConstTensorViewF in, ConstTensorViewF k, TensorViewF out) {
  auto dims = [](const std::array<int, 4>& s) {
    return "[" + std::to_string(s[0]) + ", " + std::to_string(s[1]) + ", " + std::to_string(s[2]) + ", " +
           std::to_string(s[3]) + "]";
  };
  const bool ok = in.n() == 1 && k.n() == 1 && k.c() == in.c() && k.h() == k.w() && k.h() % 2 == 1 &&
                  out.shape == in.shape;
  if (!ok) {
    throw std::invalid_argument("group_conv: expected in [1, T, H, W], kernels [1, T, K, K] with K odd, out like in; "
                                "got in " + dims(in.shape) + ", kernels " + dims(k.shape) + ", out " + dims(out.shape));
  }
}

HOPLAN_SIMD_CLONES
void add_scaled_difference(float* __restrict acc, const float* __restrict hi, const float* __restrict lo, float w,
                           int n) {
  for (int x = 0; x < n; ++x) acc[x] += w * (hi[x] - lo[x]);
}

HOPLAN_SIMD_CLONES
void add_scaled(float* __restrict acc, const float* __restrict src, float w, int n) {
  for (int x = 0; x < n; ++x) acc[x] += w * src[x];
}

struct Tap {
  int row, col;
  float w;
};
struct Run {
  int row, begin, end;  // kernel columns [begin, end)
  float w;
};

// Longest run of equal non-zero weights per kernel row (if >= 3 long), other taps apart.
void decompose(const float* k, int size, std::vector<Run>& runs, std::vector<Tap>& taps) {
  runs.clear();
  taps.clear();
  for (int i = 0; i < size; ++i) {
    const float* row = k + static_cast<std::size_t>(i) * size;
    int best_begin = 0, best_len = 0;
    for (int j = 0; j < size;) {
      int e = j + 1;
      while (e < size && row[e] == row[j]) ++e;
      if (row[j] != 0.0f && e - j > best_len) {
        best_begin = j;
        best_len = e - j;
      }
      j = e;
    }
    if (best_len < 3) best_len = 0;
    if (best_len) runs.push_back({i, best_begin, best_begin + best_len, row[best_begin]});
    for (int j = 0; j < size; ++j) {
      if (row[j] != 0.0f && (j < best_begin || j >= best_begin + best_len)) taps.push_back({i, j, row[j]});
    }
  }
}

}  // namespace

void group_conv_direct_cpu(ConstTensorViewF in, ConstTensorViewF k, TensorViewF out) {
  check_shapes(in, k, out);
  const int h = in.h(), w = in.w(), size = k.h(), r = size / 2;
  for (int t = 0; t < in.c(); ++t) {
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        double acc = 0.0;
        for (int i = 0; i < size; ++i) {
          const int yy = y + i - r;
          if (yy < 0 || yy >= h) continue;
          for (int j = 0; j < size; ++j) {
            const int xx = x + j - r;
            if (xx < 0 || xx >= w) continue;
            acc += static_cast<double>(k.at(0, t, i, j)) * in.at(0, t, yy, xx);
          }
        }
        out.at(0, t, y, x) = static_cast<float>(acc);
      }
    }
  }
}

void group_conv_cpu(ConstTensorViewF in, ConstTensorViewF k, TensorViewF out, int threads) {
  check_shapes(in, k, out);
  const int h = in.h(), w = in.w(), size = k.h(), r = size / 2;
  const int padded = w + 2 * r;  // zero-padded row: column x of `in` at index x + r
  parallel_for(in.c(), threads, [&](int t) {
    std::vector<Run> runs;
    std::vector<Tap> taps;
    decompose(k.data + static_cast<std::size_t>(t) * size * size, size, runs, taps);
    // Padded rows and their prefix sums: prefix[j] = sum of padded[0 .. j).
    std::vector<float> rows(static_cast<std::size_t>(h) * padded, 0.0f);
    std::vector<float> prefix(static_cast<std::size_t>(h) * (padded + 1), 0.0f);
    for (int y = 0; y < h; ++y) {
      float* row = rows.data() + static_cast<std::size_t>(y) * padded;
      const float* src = in.row(0, t, y);
      for (int x = 0; x < w; ++x) row[x + r] = src[x];
      if (!runs.empty()) {
        float* p = prefix.data() + static_cast<std::size_t>(y) * (padded + 1);
        double s = 0.0;  // accumulated in double: each prefix value is rounded once
        for (int j = 0; j < padded; ++j) {
          s += row[j];
          p[j + 1] = static_cast<float>(s);
        }
      }
    }
    for (int y = 0; y < h; ++y) {
      float* acc = out.row(0, t, y);
      for (int x = 0; x < w; ++x) acc[x] = 0.0f;
      for (const Run& run : runs) {
        const int yy = y + run.row - r;
        if (yy < 0 || yy >= h) continue;
        const float* p = prefix.data() + static_cast<std::size_t>(yy) * (padded + 1);
        // sum_{j in [begin, end)} padded[x + j] = p[x + end] - p[x + begin]
        add_scaled_difference(acc, p + run.end, p + run.begin, run.w, w);
      }
      for (const Tap& tap : taps) {
        const int yy = y + tap.row - r;
        if (yy < 0 || yy >= h) continue;
        add_scaled(acc, rows.data() + static_cast<std::size_t>(yy) * padded + tap.col, tap.w, w);
      }
    }
  });
}

}  // namespace hoplan::kernels
