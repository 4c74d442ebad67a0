// The raster kernel's CPU scan: the coverage predicate (sample_winding), the scanline
// converter with exact integer edge stepping, and the brute-force oracle.
#include <algorithm>
#include <cmath>
#include <optional>
#include <string>

#include "kernels/raster.h"
#include "kernels/detail/scratch_impl.h"

namespace hoplan::kernels {

int sample_winding(const PreparedRaster& prepared, const RasterPrimitive& p, std::int64_t su, std::int64_t sv) {
  int winding = 0;
  for (int k = 0; k < p.edge_count; ++k) {
    const RasterEdge& e = prepared.edges[static_cast<std::size_t>(p.first_edge + k)];
    const bool up = e.v0 < e.v1;
    const std::int64_t lo_u = up ? e.u0 : e.u1, lo_v = up ? e.v0 : e.v1;
    const std::int64_t hi_u = up ? e.u1 : e.u0, hi_v = up ? e.v1 : e.v0;
    if (lo_v <= sv && sv < hi_v && (su - lo_u) * (hi_v - lo_v) < (hi_u - lo_u) * (sv - lo_v)) {
      winding += up ? 1 : -1;
    }
  }
  return winding;
}

namespace {

[[noreturn]] void fail(const std::string& what) { throw RasterInputError("rasterize: " + what); }

void check_output(const PreparedRaster& prepared, const TensorViewF& out) {
  if (out.n() != 1 || out.c() != prepared.channels || out.h() != prepared.grid.rows ||
      out.w() != prepared.grid.cols) {
    fail("output tensor must be [1, " + std::to_string(prepared.channels) + ", " +
         std::to_string(prepared.grid.rows) + ", " + std::to_string(prepared.grid.cols) + "], got [" +
         std::to_string(out.n()) + ", " + std::to_string(out.c()) + ", " + std::to_string(out.h()) + ", " +
         std::to_string(out.w()) + "]");
  }
}

// Exact floor(m / d) and m mod d for d > 0 and |m| < 2^52, from an approximate
// quotient m * (1/d) in double (off by at most a few units) and an exact correction.
inline void floor_divmod(std::int64_t m, std::int64_t d, double inv_d, std::int64_t& q, std::int64_t& r) {
  q = static_cast<std::int64_t>(static_cast<double>(m) * inv_d);
  r = m - q * d;
  while (r < 0) {
    --q;
    r += d;
  }
  while (r >= d) {
    ++q;
    r -= d;
  }
}

// An edge being stepped down the sample rows. For sample row position sv, the samples
// strictly left of the edge's crossing are the sample columns J < k with
//   k = ceil(M / D),  M = lo_u*dv + du*(sv - lo_v) - off*dv,  D = step*dv,
// which is sample_winding's inequality solved for J. M grows by du*step per sample row,
// so k is stepped exactly as quotient + remainder, with no division per row.
struct ActiveEdge {
  std::int64_t q, r, d;  // M = q*D + r with 0 <= r < D (D = d)
  std::int64_t iq, ir;   // per-row increment of M, as quotient and remainder
  std::int32_t hi_v;
  int winding;

  std::int64_t k() const { return q + (r > 0 ? 1 : 0); }
  void step() {
    q += iq;
    r += ir;
    if (r >= d) {
      ++q;
      r -= d;
    }
  }
};

ActiveEdge start_edge(const RasterEdge& e, std::int64_t sv, std::int64_t step, std::int64_t off) {
  const bool up = e.v0 < e.v1;
  const std::int64_t lo_u = up ? e.u0 : e.u1, lo_v = up ? e.v0 : e.v1;
  const std::int64_t du = (up ? e.u1 : e.u0) - lo_u;
  ActiveEdge a;
  a.hi_v = up ? e.v1 : e.v0;
  a.winding = up ? 1 : -1;
  const std::int64_t dv = a.hi_v - lo_v;
  a.d = step * dv;
  const double inv_d = 1.0 / static_cast<double>(a.d);  // one divide serves both quotients
  floor_divmod(du * step, a.d, inv_d, a.iq, a.ir);
  floor_divmod(lo_u * dv + du * (sv - lo_v) - off * dv, a.d, inv_d, a.q, a.r);
  return a;
}

struct Event {
  std::int64_t k;
  int winding;
};

struct Pending {
  std::int32_t lo_v;
  std::int32_t edge;
};

}  // namespace

struct RasterScanBuffers {
  std::vector<Pending> pending;  // sorted by lo_v
  std::vector<ActiveEdge> active;
  std::vector<Event> events;
  std::vector<std::int32_t> counts;  // per pixel column, anti-aliased mode
};

template class KernelScratch<RasterScanBuffers>;

namespace {

using ScanlineScratch = RasterScanBuffers;

// dst[i] = max(dst[i], value) for i in [0, n): the hard-mode span write.
inline void fill_max(float* __restrict dst, std::int64_t n, float value) {
  for (std::int64_t i = 0; i < n; ++i) dst[i] = std::max(dst[i], value);
}

template <typename T, typename Less>
void insertion_sort(std::vector<T>& v, Less less) {
  for (std::size_t i = 1; i < v.size(); ++i) {
    T x = v[i];
    std::size_t j = i;
    for (; j > 0 && less(x, v[j - 1]); --j) v[j] = v[j - 1];
    v[j] = x;
  }
}

// Adds 1 to counts[j / kSpa] for every sample column j in [a, b).
template <int kSpa>
inline void add_samples(std::int32_t* __restrict counts, std::int64_t a, std::int64_t b) {
  const std::int64_t c0 = a / kSpa, c1 = (b - 1) / kSpa;  // a, b >= 0
  if (c0 == c1) {
    counts[c0] += static_cast<std::int32_t>(b - a);
    return;
  }
  counts[c0] += static_cast<std::int32_t>(kSpa * (c0 + 1) - a);
  for (std::int64_t c = c0 + 1; c < c1; ++c) counts[c] += kSpa;
  counts[c1] += static_cast<std::int32_t>(b - kSpa * c1);
}

template <int kSpa>
void scan_primitive(const PreparedRaster& pr, const RasterPrimitive& p, TensorViewF out, ScanlineScratch& s) {
  constexpr bool kHard = kSpa == 1;
  constexpr int spa = kSpa;
  const std::int64_t step = kSubpixelOne / spa;
  const std::int64_t off = step / 2;
  const std::int64_t total = static_cast<std::int64_t>(pr.grid.cols) * spa;
  const float inv = 1.0f / static_cast<float>(spa * spa);
  const RasterEdge* edges = pr.edges.data() + p.first_edge;
  const float value = p.value;  // a local: stores to the raster cannot alias it

  s.pending.clear();
  s.active.clear();
  for (int k = 0; k < p.edge_count; ++k) s.pending.push_back({std::min(edges[k].v0, edges[k].v1), k});
  std::sort(s.pending.begin(), s.pending.end(), [](const Pending& a, const Pending& b) { return a.lo_v < b.lo_v; });
  std::size_t next = 0;
  if constexpr (!kHard) {
    if (s.counts.size() < static_cast<std::size_t>(pr.grid.cols)) s.counts.assign(static_cast<std::size_t>(pr.grid.cols), 0);
  }

  for (int row = p.row0; row <= p.row1; ++row) {
    float* dst = out.row(0, p.channel, row);
    std::int64_t touch_lo = total, touch_hi = 0;  // sample columns touched in this pixel row
    // Covered sample columns [a, b) of the current sample row.
    auto emit_span = [&](std::int64_t a, std::int64_t b) {
      if constexpr (kHard) {
        fill_max(dst + a, b - a, value);
      } else {
        add_samples<kSpa>(s.counts.data(), a, b);
        touch_lo = std::min(touch_lo, a);
        touch_hi = std::max(touch_hi, b);
      }
    };
    for (int i = 0; i < spa; ++i) {
      const std::int64_t sv = sample_position(row, i, spa);
      // Retire finished edges, step the rest, bring in new ones.
      ActiveEdge* act = s.active.data();
      const std::size_t n_active = s.active.size();
      std::size_t kept = 0;
      for (std::size_t a = 0; a < n_active; ++a) {
        if (act[a].hi_v <= sv) continue;
        ActiveEdge e = act[a];
        e.step();
        act[kept++] = e;
      }
      s.active.resize(kept);
      while (next < s.pending.size() && s.pending[next].lo_v <= sv) {
        const RasterEdge& e = edges[s.pending[next++].edge];
        if (std::max(e.v0, e.v1) <= sv) continue;  // lies entirely between two sample rows
        s.active.push_back(start_edge(e, sv, step, off));
      }
      if (s.active.empty()) continue;
      if (s.active.size() == 2) {  // the common case (convex rows): one span, no sort
        const ActiveEdge& e0 = s.active[0];
        const ActiveEdge& e1 = s.active[1];
        if (e0.winding + e1.winding == 0) {
          std::int64_t a = std::clamp<std::int64_t>(e0.k(), 0, total);
          std::int64_t b = std::clamp<std::int64_t>(e1.k(), 0, total);
          if (a > b) std::swap(a, b);
          if (a < b) emit_span(a, b);
          continue;
        }
      }
      s.events.clear();
      int winding = 0;
      for (const ActiveEdge& a : s.active) {
        s.events.push_back({std::clamp<std::int64_t>(a.k(), 0, total), a.winding});
        winding += a.winding;
      }
      insertion_sort(s.events, [](const Event& a, const Event& b) { return a.k < b.k; });
      // Samples J < events[0].k are left of every crossing: winding = sum of all.
      std::int64_t pos = 0;
      for (const Event& e : s.events) {
        if (winding != 0 && e.k > pos) emit_span(pos, e.k);
        winding -= e.winding;
        pos = e.k;
      }
    }
    if constexpr (!kHard) {  // write this pixel row's coverage and reset its counts
      std::int32_t* counts = s.counts.data();
      float* __restrict row_out = dst;
      for (std::int64_t c = touch_lo / spa; c < (touch_hi + spa - 1) / spa; ++c) {
        // A select, not a branch: uncovered pixels keep whatever the output holds.
        const float v = counts[c] ? value * (static_cast<float>(counts[c]) * inv) : -INFINITY;
        row_out[c] = std::max(row_out[c], v);
        counts[c] = 0;
      }
    }
  }
}

}  // namespace

void rasterize_cpu(const PreparedRaster& prepared, TensorViewF out, RasterScratch* scratch) {
  check_output(prepared, out);
  std::optional<RasterScratch> local;
  ScanlineScratch& s = buffers_of(scratch, local);
  for (const RasterPrimitive& p : prepared.primitives) {
    switch (prepared.samples_per_axis) {
      case 1: scan_primitive<1>(prepared, p, out, s); break;
      case 2: scan_primitive<2>(prepared, p, out, s); break;
      default: scan_primitive<4>(prepared, p, out, s); break;
    }
  }
}

void rasterize_cpu_bruteforce(const PreparedRaster& prepared, TensorViewF out) {
  check_output(prepared, out);
  const int spa = prepared.samples_per_axis;
  const float inv = 1.0f / static_cast<float>(spa * spa);
  for (const RasterPrimitive& p : prepared.primitives) {
    for (int row = p.row0; row <= p.row1; ++row) {
      for (int col = p.col0; col <= p.col1; ++col) {
        int inside = 0;
        for (int i = 0; i < spa; ++i) {
          for (int j = 0; j < spa; ++j) {
            inside += sample_winding(prepared, p, sample_position(col, j, spa), sample_position(row, i, spa)) != 0;
          }
        }
        if (inside) {
          float& d = out.at(0, p.channel, row, col);
          d = std::max(d, p.value * (static_cast<float>(inside) * inv));
        }
      }
    }
  }
}

}  // namespace hoplan::kernels
