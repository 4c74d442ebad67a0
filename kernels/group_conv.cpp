#include "kernels/group_conv.h"

#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "kernels/detail/parallel.h"

#include "kernels/detail/simd.h"
#include "kernels/detail/scratch_impl.h"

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

// Output columns are computed kBlock at a time with the partial sums in registers
// (7 vectors of 16 floats: half a 224-pixel row; GCC vector extensions, lowered to AVX-512, AVX2 or SSE by
// the clone), so each term costs loads and multiply-adds but no store.
using detail::kLanes;
using detail::load16;
using detail::v16;
constexpr int kVectors = 7;
constexpr int kBlock = kLanes * kVectors;

// kBlock output columns [x0, x0 + kBlock) of one row: sum of the runs
// w * (hi[x] - lo[x]) and the taps w * src[x]. Reads up to kBlock columns past the
// row's end (the buffers have that slack); writes only n.
HOPLAN_SIMD_CLONES
void conv_block(float* __restrict out, int n, const float* const* hi, const float* const* lo, const float* run_w,
                int runs, const float* const* src, const float* tap_w, int taps, int x0) {
  v16 acc[kVectors] = {};
  for (int k = 0; k < runs; ++k) {
    const float* h = hi[k] + x0;
    const float* l = lo[k] + x0;
    const v16 w = v16{} + run_w[k];
    for (int v = 0; v < kVectors; ++v) acc[v] += w * (load16(h + v * kLanes) - load16(l + v * kLanes));
  }
  for (int k = 0; k < taps; ++k) {
    const float* s = src[k] + x0;
    const v16 w = v16{} + tap_w[k];
    for (int v = 0; v < kVectors; ++v) acc[v] += w * load16(s + v * kLanes);
  }
  float tmp[kBlock];
  __builtin_memcpy(tmp, acc, sizeof tmp);
  for (int i = 0; i < n; ++i) out[i] = tmp[i];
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

namespace {

// The buffers of one timestep's convolution, reused for the next timestep of its chunk.
struct StepBuffers {
  std::vector<Run> runs;
  std::vector<Tap> taps;
  std::vector<float> rows, prefix;
  std::vector<const float*> hi, lo, src;
  std::vector<float> run_w, tap_w;
};

}  // namespace

struct GroupConvBuffers {
  std::vector<StepBuffers> sets;  // [chunks]
};
template class KernelScratch<GroupConvBuffers>;

void group_conv_cpu(ConstTensorViewF in, ConstTensorViewF k, TensorViewF out, int threads,
                    GroupConvScratch* scratch) {
  check_shapes(in, k, out);
  std::optional<GroupConvScratch> local;
  std::vector<StepBuffers>& sets = buffers_of(scratch, local).sets;
  // One buffer set per chunk of consecutive timesteps, a chunk per thread: each set is
  // reused step after step while it is in cache, and no two threads share one.
  const int steps = in.c();
  const int chunks = std::min(threads > 0 ? threads : default_threads(), steps);
  if (sets.size() < static_cast<std::size_t>(chunks)) sets.resize(static_cast<std::size_t>(chunks));
  const int h = in.h(), w = in.w(), size = k.h(), r = size / 2;
  const int padded = w + 2 * r;  // zero-padded row: column x of `in` at index x + r
  auto conv_step = [&](int t, StepBuffers& buffers) {
    auto& [runs, taps, rows, prefix, hi, lo, src, run_w, tap_w] = buffers;
    // At their bounds (a run per kernel row, a tap per weight) at once: the counts change
    // with the heading, and growing them later would allocate in a later step.
    const std::size_t weights = static_cast<std::size_t>(size) * size;
    const std::size_t kernel_rows = static_cast<std::size_t>(size);
    runs.reserve(kernel_rows);
    hi.reserve(kernel_rows);
    lo.reserve(kernel_rows);
    run_w.reserve(kernel_rows);
    taps.reserve(weights);
    src.reserve(weights);
    tap_w.reserve(weights);
    decompose(k.data + static_cast<std::size_t>(t) * size * size, size, runs, taps);
    // Padded rows and their prefix sums: prefix[j] = sum of padded[0 .. j).
    // kBlock floats of slack: the last block of the last row reads past its end.
    rows.assign(static_cast<std::size_t>(h) * padded + kBlock, 0.0f);
    prefix.assign(static_cast<std::size_t>(h) * (padded + 1) + kBlock, 0.0f);
    for (int y = 0; y < h; ++y) {
      float* row = rows.data() + static_cast<std::size_t>(y) * padded;
      const float* from = in.row(0, t, y);
      for (int x = 0; x < w; ++x) row[x + r] = from[x];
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
      // The terms of this output row; kernel rows outside the image drop out (zero padding).
      hi.clear();
      lo.clear();
      src.clear();
      run_w.clear();
      tap_w.clear();
      for (const Run& run : runs) {
        const int yy = y + run.row - r;
        if (yy < 0 || yy >= h) continue;
        const float* p = prefix.data() + static_cast<std::size_t>(yy) * (padded + 1);
        // sum_{j in [begin, end)} padded[x + j] = p[x + end] - p[x + begin]
        hi.push_back(p + run.end);
        lo.push_back(p + run.begin);
        run_w.push_back(run.w);
      }
      for (const Tap& tap : taps) {
        const int yy = y + tap.row - r;
        if (yy < 0 || yy >= h) continue;
        src.push_back(rows.data() + static_cast<std::size_t>(yy) * padded + tap.col);
        tap_w.push_back(tap.w);
      }
      float* dst = out.row(0, t, y);
      for (int x0 = 0; x0 < w; x0 += kBlock) {
        conv_block(dst + x0, std::min(kBlock, w - x0), hi.data(), lo.data(), run_w.data(), static_cast<int>(hi.size()),
                   src.data(), tap_w.data(), static_cast<int>(src.size()), x0);
      }
    }
  };
  parallel_for(chunks, chunks, [&](int c) {
    const int begin = static_cast<int>(static_cast<long>(steps) * c / chunks);
    const int end = static_cast<int>(static_cast<long>(steps) * (c + 1) / chunks);
    for (int t = begin; t < end; ++t) conv_step(t, sets[static_cast<std::size_t>(c)]);
  });
}

}  // namespace hoplan::kernels
