// The raster kernel's CPU scan: the coverage predicate (sample_winding), the scanline
// converter (exact crossings per edge and row, filed per row), and the brute-force oracle.
#include <algorithm>
#include <cmath>
#include <optional>
#include <string>

#include "kernels/raster.h"
#include "kernels/detail/scratch_impl.h"
#include "kernels/detail/simd.h"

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

// Per-row crossing events of one primitive. A crossing at sample column k by an edge going
// down (+v, winding +1) or up (-1) packs as 2k + 1 or 2k: sorting the packed values sorts
// by column.
inline std::int32_t pack_event(std::int64_t k, bool up) { return static_cast<std::int32_t>(2 * k + (up ? 1 : 0)); }
inline std::int64_t event_column(std::int32_t e) { return e >> 1; }
inline int event_winding(std::int32_t e) { return (e & 1) ? 1 : -1; }

// Round to nearest for |x| < 2^51 without a libm call (SSE2 has no vector round): adding
// and removing 1.5 * 2^52 leaves the integer part.
inline double round_to_integer(double x) {
  constexpr double kMagic = 6755399441055744.0;  // 1.5 * 2^52
  return (x + kMagic) - kMagic;
}

}  // namespace

struct EdgeRows {
  std::int32_t begin, end;  // the sample rows an edge crosses, [begin, end)
};

struct RasterScanBuffers {
  std::vector<EdgeRows> edge_rows;
  std::vector<std::int32_t> rows;     // per sample row: crossing counts, then columns or event offsets
  std::vector<std::int32_t> events;   // packed crossings, grouped by sample row
  std::vector<std::int32_t> counts;   // per pixel column, anti-aliased mode
};

template class KernelScratch<RasterScanBuffers>;

namespace {

using ScanlineScratch = RasterScanBuffers;

// dst[i] = max(dst[i], value) for i in [0, n): the hard-mode span write. Most spans are a
// few pixels (a polyline's width): those take a plain loop, since a vector loop's entry and
// remainder code would cost more than the span. (Overlapping 8- and 4-wide vectors with no
// remainder loop were tried: no faster.)
inline void fill_max(float* __restrict dst, std::int64_t n, float value) {
  if (n <= 8) {
#pragma GCC unroll 1
    for (std::int64_t i = 0; i < n; ++i) dst[i] = std::max(dst[i], value);
    return;
  }
  for (std::int64_t i = 0; i < n; ++i) dst[i] = std::max(dst[i], value);
}

inline void insertion_sort(std::int32_t* v, int n) {
  for (int i = 1; i < n; ++i) {
    const std::int32_t x = v[i];
    int j = i;
    for (; j > 0 && x < v[j - 1]; --j) v[j] = v[j - 1];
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

// ceil(x / 2^shift) for any sign (>> on a negative value is a floor in C++20).
inline std::int64_t ceil_shift(std::int64_t x, int shift) { return -((-x) >> shift); }

// The crossings of one edge, as a function of its sample row. An edge crosses the sample
// rows sv with lo_v <= sv < hi_v; at each, the samples strictly left of its crossing are
// the sample columns J < k with
//   k = ceil(M / D),  M = lo_u*dv + du*(sv - lo_v) - off*dv,  D = step*dv,
// which is sample_winding's inequality solved for J. M is linear in the row, so the rows
// of one edge are independent (no stepping chain, and the compiler may vectorise).
//
// Exactness: |M| < 2^46 and D < 2^31, so M, q*D and M - q*D are exact in double, and
// q = round(M * (1/D)) is within 0.5 of M / D; the exact remainder's sign then gives the
// ceiling. Rows never divide.
template <int kStepShift, typename Sink>
__attribute__((always_inline)) inline void edge_columns(const RasterEdge& e, std::int64_t base, std::int64_t ib,
                                                        std::int64_t ie, std::int64_t total, Sink sink) {
  constexpr std::int64_t step = std::int64_t{1} << kStepShift;
  constexpr std::int64_t off = step / 2;
  const bool up = e.v0 < e.v1;
  const std::int64_t lo_u = up ? e.u0 : e.u1, lo_v = up ? e.v0 : e.v1;
  const std::int64_t du = (up ? e.u1 : e.u0) - lo_u;
  const std::int64_t dv = (up ? e.v1 : e.v0) - lo_v;
  const double d = static_cast<double>(step * dv);
  const double inv_d = 1.0 / d;
  const double m0 = static_cast<double>(lo_u * dv + du * (base + ib * step - lo_v) - off * dv);
  const double dm = static_cast<double>(du * step);
  const double hi_k = static_cast<double>(total);
  for (std::int64_t i = ib; i < ie; ++i) {
    const double m = m0 + dm * static_cast<double>(i - ib);
    const double q = round_to_integer(m * inv_d);
    sink(i, static_cast<std::int32_t>(std::clamp(q + (m - q * d > 0.0 ? 1.0 : 0.0), 0.0, hi_k)));
  }
}

// One primitive. Pass 1 finds each edge's sample rows and counts, per row, the crossings
// of edges going down (+v, winding +1) and up. When every row has one of each or none (a
// convex piece, most lane polygons), pass 2 writes the two columns of each row into two
// arrays and the row covers the columns between them. Otherwise it files every crossing
// under its row, and the row covers the columns where the winding number of its sorted
// crossings is not zero.
template <int kSpa>
__attribute__((always_inline)) inline void scan_primitive(const PreparedRaster& pr, const RasterPrimitive& p, TensorViewF out, ScanlineScratch& s) {
  constexpr bool kHard = kSpa == 1;
  constexpr int kStepShift = kSubpixelBits - (kSpa == 1 ? 0 : kSpa == 2 ? 1 : 2);
  constexpr std::int64_t step = std::int64_t{1} << kStepShift;
  const std::int64_t total = static_cast<std::int64_t>(pr.grid.cols) * kSpa;
  const float inv = 1.0f / static_cast<float>(kSpa * kSpa);
  const RasterEdge* edges = pr.edges.data() + p.first_edge;
  const float value = p.value;  // a local: stores to the raster cannot alias it
  const int n_rows = (p.row1 - p.row0 + 1) * kSpa;                             // sample rows
  const std::int64_t base = std::int64_t{p.row0} * kSubpixelOne + step / 2;  // sv of sample row 0

  const std::size_t stride = static_cast<std::size_t>(n_rows) + 1;
  if (s.rows.size() < 3 * stride) s.rows.resize(3 * stride);  // down, up, and the event offsets
  if constexpr (!kHard) {
    if (s.counts.size() < static_cast<std::size_t>(pr.grid.cols)) s.counts.assign(static_cast<std::size_t>(pr.grid.cols), 0);
  }
  std::int64_t touch_lo = total, touch_hi = 0;  // sample columns touched in this pixel row
  // Covered sample columns [a, b) of sample row i.
  const auto emit_span = [&](int i, std::int64_t a, std::int64_t b) {
    if constexpr (kHard) {
      fill_max(out.row(0, p.channel, p.row0 + i) + a, b - a, value);
    } else {
      add_samples<kSpa>(s.counts.data(), a, b);
      touch_lo = std::min(touch_lo, a);
      touch_hi = std::max(touch_hi, b);
    }
  };
  // After pixel row i / kSpa's last sample row: write its coverage, reset its counts.
  const auto end_sample_row = [&](int i) {
    if constexpr (!kHard) {
      if (i % kSpa != kSpa - 1 || touch_lo >= touch_hi) return;
      std::int32_t* __restrict counts = s.counts.data();
      float* __restrict row_out = out.row(0, p.channel, p.row0 + i / kSpa);
      const int c_end = static_cast<int>((touch_hi + kSpa - 1) / kSpa);
      for (int c = static_cast<int>(touch_lo / kSpa); c < c_end; ++c) {
        // A select, not a branch: uncovered pixels keep whatever the output holds.
        const float v = counts[c] ? value * (static_cast<float>(counts[c]) * inv) : -INFINITY;
        row_out[c] = std::max(row_out[c], v);
        counts[c] = 0;
      }
      touch_lo = total;
      touch_hi = 0;
    } else {
      (void)i;
    }
  };

  // Rows of one span each, [min, max) of their two columns (an empty span where none).
  const auto emit_one_span_rows = [&](const std::int32_t* down_col, const std::int32_t* up_col) {
    if constexpr (kHard) {
      for (int i = 0; i < n_rows; ++i) {
        const std::int32_t a = std::min(down_col[i], up_col[i]), b = std::max(down_col[i], up_col[i]);
        if (a < b) emit_span(i, a, b);
      }
    } else {
      // A pixel row's kSpa spans at once: the pixels every span covers whole are full
      // coverage (value * (kSpa^2 * inv) is value), and only the pixels near the ends are
      // counted sample by sample.
      for (int pixel_row = 0; pixel_row < n_rows / kSpa; ++pixel_row) {
        std::int64_t a[kSpa], b[kSpa];
        std::int64_t lo = total, hi = 0, full_lo = 0, full_hi = total / kSpa;
        for (int j = 0; j < kSpa; ++j) {
          const int i = pixel_row * kSpa + j;
          a[j] = std::min(down_col[i], up_col[i]);
          b[j] = std::max(down_col[i], up_col[i]);
          if (a[j] >= b[j]) {
            a[j] = b[j] = 0;
            full_hi = 0;  // a sample row without a span: no pixel is full
            continue;
          }
          lo = std::min(lo, a[j]);
          hi = std::max(hi, b[j]);
          full_lo = std::max(full_lo, (a[j] + kSpa - 1) / kSpa);
          full_hi = std::min(full_hi, b[j] / kSpa);
        }
        if (lo >= hi) continue;
        float* dst = out.row(0, p.channel, p.row0 + pixel_row);
        const auto count_pixel = [&](std::int64_t c) {
          std::int64_t inside = 0;
          for (int j = 0; j < kSpa; ++j) inside += std::max<std::int64_t>(0, std::min(b[j], (c + 1) * kSpa) - std::max(a[j], c * kSpa));
          if (inside) dst[c] = std::max(dst[c], value * (static_cast<float>(inside) * inv));
        };
        const std::int64_t c_lo = lo / kSpa, c_hi = (hi + kSpa - 1) / kSpa;
        if (full_lo < full_hi) {
          for (std::int64_t c = c_lo; c < full_lo; ++c) count_pixel(c);
          fill_max(dst + full_lo, full_hi - full_lo, value);
          for (std::int64_t c = full_hi; c < c_hi; ++c) count_pixel(c);
        } else {
          for (std::int64_t c = c_lo; c < c_hi; ++c) count_pixel(c);
        }
      }
    }
  };
  // Pass 1: each edge's rows, and the per-row counts as difference arrays.
  if (s.edge_rows.size() < static_cast<std::size_t>(p.edge_count)) s.edge_rows.resize(static_cast<std::size_t>(p.edge_count));
  std::int32_t* down_diff = s.rows.data();
  std::int32_t* up_diff = down_diff + stride;
  std::fill(down_diff, down_diff + 2 * stride, 0);
  EdgeRows* edge_rows = s.edge_rows.data();
  for (int k = 0; k < p.edge_count; ++k) {
    const RasterEdge& e = edges[k];
    const std::int64_t lo = std::min(e.v0, e.v1), hi = std::max(e.v0, e.v1);
    const auto ib = static_cast<std::int32_t>(std::clamp<std::int64_t>(ceil_shift(lo - base, kStepShift), 0, n_rows));
    const auto ie = static_cast<std::int32_t>(std::clamp<std::int64_t>(ceil_shift(hi - base, kStepShift), 0, n_rows));
    edge_rows[k] = {ib, ie};
    if (ib < ie) {
      std::int32_t* diff = e.v0 < e.v1 ? down_diff : up_diff;
      ++diff[ib];
      --diff[ie];
    }
  }
  std::int32_t downs = 0, ups = 0, filed = 0;
  bool one_span = true;
  std::int32_t* row_end = up_diff + stride;  // per row: where its events begin, then end
  for (int i = 0; i < n_rows; ++i) {
    downs += down_diff[i];
    ups += up_diff[i];
    one_span &= downs == ups && downs <= 1;
    row_end[i] = filed;
    filed += downs + ups;
  }
  if (filed == 0) return;

  if (one_span) {
    // Pass 2: the two columns of every row (rows no edge crosses keep an empty span).
    std::int32_t* down_col = down_diff;  // the counts are no longer needed
    std::int32_t* up_col = up_diff;
    std::fill(down_col, down_col + 2 * stride, 0);
    for (int k = 0; k < p.edge_count; ++k) {
      std::int32_t* __restrict col = edges[k].v0 < edges[k].v1 ? down_col : up_col;
      edge_columns<kStepShift>(edges[k], base, edge_rows[k].begin, edge_rows[k].end, total,
                               [col](std::int64_t i, std::int32_t c) { col[i] = c; });
    }
    emit_one_span_rows(down_col, up_col);
    return;
  }

  // Pass 2: every crossing's column, filed under its row.
  if (s.events.size() < static_cast<std::size_t>(filed)) s.events.resize(static_cast<std::size_t>(filed));
  std::int32_t* events = s.events.data();
  for (int k = 0; k < p.edge_count; ++k) {
    const bool up = edges[k].v0 < edges[k].v1;
    edge_columns<kStepShift>(edges[k], base, edge_rows[k].begin, edge_rows[k].end, total,
                             [=](std::int64_t i, std::int32_t c) { events[row_end[i]++] = pack_event(c, up); });
  }
  for (int i = 0; i < n_rows; ++i) {
    std::int32_t* ev = events + (i == 0 ? 0 : row_end[i - 1]);
    const int n = static_cast<int>(events + row_end[i] - ev);
    if (n == 2 && ((ev[0] ^ ev[1]) & 1)) {  // one down and one up crossing: one span, no sort
      const std::int64_t a = event_column(std::min(ev[0], ev[1])), b = event_column(std::max(ev[0], ev[1]));
      if (a < b) emit_span(i, a, b);
    } else if (n > 0) {
      insertion_sort(ev, n);
      int winding = 0;
      for (int j = 0; j < n; ++j) winding += event_winding(ev[j]);
      // Samples J < the first crossing are left of every crossing: winding = sum of all.
      std::int64_t pos = 0;
      for (int j = 0; j < n; ++j) {
        const std::int64_t k = event_column(ev[j]);
        if (winding != 0 && k > pos) emit_span(i, pos, k);
        winding -= event_winding(ev[j]);
        pos = k;
      }
    }
    end_sample_row(i);
  }
}

// Hard mode, a primitive flagged as convex pieces (PreparedRaster::edge_flags): each piece
// alone, max-combined. A convex piece has, in each sample row it spans, exactly one edge
// going down and one going up (its boundary is two v-monotone chains), so it needs neither
// the crossing counts nor a sort: its rows' two columns are written straight, and the row
// covers the columns between them.
__attribute__((always_inline)) inline void scan_pieces_hard(const PreparedRaster& pr, const RasterPrimitive& p, TensorViewF out,
                                                            ScanlineScratch& s) {
  constexpr int kStepShift = kSubpixelBits;
  const std::int64_t total = pr.grid.cols;
  const RasterEdge* edges = pr.edges.data() + p.first_edge;
  const std::uint8_t* flags = pr.edge_flags.data() + p.first_edge;
  const float value = p.value;
  const int n_rows = p.row1 - p.row0 + 1;
  const std::int64_t base = std::int64_t{p.row0} * kSubpixelOne + kSubpixelOne / 2;
  if (s.rows.size() < 2 * static_cast<std::size_t>(n_rows)) s.rows.resize(2 * static_cast<std::size_t>(n_rows));
  std::int32_t* __restrict down_col = s.rows.data();
  std::int32_t* __restrict up_col = down_col + n_rows;
  int first = 0;
  for (int k = 0; k < p.edge_count; ++k) {
    if (!(flags[k] & PreparedRaster::kPieceEnd)) continue;
    std::int32_t lo = n_rows, hi = 0;  // the piece's sample rows
    for (int j = first; j <= k; ++j) {
      const RasterEdge& e = edges[j];
      const auto ib = static_cast<std::int32_t>(std::clamp<std::int64_t>(ceil_shift(std::min(e.v0, e.v1) - base, kStepShift), 0, n_rows));
      const auto ie = static_cast<std::int32_t>(std::clamp<std::int64_t>(ceil_shift(std::max(e.v0, e.v1) - base, kStepShift), 0, n_rows));
      if (ib >= ie) continue;
      lo = std::min(lo, ib);
      hi = std::max(hi, ie);
      std::int32_t* col = e.v0 < e.v1 ? down_col : up_col;
      edge_columns<kStepShift>(e, base, ib, ie, total, [col](std::int64_t i, std::int32_t c) { col[i] = c; });
    }
    for (int i = lo; i < hi; ++i) {
      const std::int32_t a = std::min(down_col[i], up_col[i]), b = std::max(down_col[i], up_col[i]);
      if (a < b) fill_max(out.row(0, p.channel, p.row0 + i) + a, b - a, value);
    }
    first = k + 1;
  }
}

bool is_pieces(const PreparedRaster& pr, const RasterPrimitive& p) {
  return pr.edge_flags.size() == pr.edges.size() && p.edge_count > 0 &&
         (pr.edge_flags[static_cast<std::size_t>(p.first_edge)] & PreparedRaster::kPieces);
}

}  // namespace

HOPLAN_SIMD_CLONES void rasterize_cpu(const PreparedRaster& prepared, TensorViewF out, RasterScratch* scratch) {
  check_output(prepared, out);
  std::optional<RasterScratch> local;
  ScanlineScratch& s = buffers_of(scratch, local);
  for (const RasterPrimitive& p : prepared.primitives) {
    switch (prepared.samples_per_axis) {
      case 1:
        if (is_pieces(prepared, p)) {
          scan_pieces_hard(prepared, p, out, s);
        } else {
          scan_primitive<1>(prepared, p, out, s);
        }
        break;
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
