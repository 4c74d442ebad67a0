#pragma once
// The convolution GEMM: C[M x N] = A[M x K] * B[K x N] with a fused epilogue, where A is
// the weights (output channels x taps, packed once at load), B the input patches (taps x
// output pixels, packed by the caller into L2-sized blocks straight from the image: no
// im2col buffer) and C the output planes. The micro-kernel keeps a kMr x kNr tile of C in
// registers: 14 x 32 as 28 zmm accumulators on AVX-512 (~187 GFLOP/s on one Zen 5 core,
// 87 % of its FMA peak), the same tile in column passes of 8 on AVX2 and of 4 on SSE2.
#include <cstddef>
#include <vector>

namespace hoplan::kernels::detail {

inline constexpr int kMr = 14;   // output channels per register tile
inline constexpr int kNr = 32;   // output pixels per register tile (one packed B panel)
inline constexpr int kKc = 256;  // the deepest packed block (a B panel: 32 KiB, L1)

// A in micro-panels: for each depth block, for each group of kMr rows, kc x kMr floats
// (row index fastest, zero rows past M).
struct PackedA {
  int m = 0, k = 0;
  std::vector<int> k_begin;  // depth blocks: [k_begin[b], k_begin[b + 1]), the last = k
  std::vector<float> data;
  int panels() const { return (m + kMr - 1) / kMr; }
  int blocks() const { return static_cast<int>(k_begin.size()) - 1; }
  const float* panel(int block, int p) const {
    return data.data() + static_cast<std::size_t>(k_begin[static_cast<std::size_t>(block)]) * panels() * kMr +
           static_cast<std::size_t>(p) * (k_begin[static_cast<std::size_t>(block) + 1] - k_begin[static_cast<std::size_t>(block)]) * kMr;
  }
};

// Depth blocks of near-equal size <= kKc.
std::vector<int> depth_blocks(int k);
// Packs A into `out`, reusing its storage.
void pack_a(const float* a, int m, int k, int lda, PackedA& out);

// Applied to each C row when its last depth block is stored: + bias[row], + residual
// (laid out as C), then max(0, .).
struct Epilogue {
  const float* bias = nullptr;
  const float* residual = nullptr;
  bool relu = false;
};

// One register tile: C[mr x nr] at c (leading dimension ldc) = (accumulate ? C : 0) +
// A panel (kc x kMr) * B panel (kc x kNr), rows from `row0` of the whole C (for the
// bias), epilogue applied when `last`. mr <= kMr, nr <= kNr; the panels are zero-padded.
void micro_tile(int kc, const float* a_panel, const float* b_panel, float* c, std::ptrdiff_t ldc, int mr, int nr,
                bool accumulate, bool last, const Epilogue& e, int row0);

// micro_tile with B rows read in place, step kk's at base + offsets[kk] (kNr floats are
// read, whatever nr is), and no epilogue: the phase-grid convolution's tile.
void offset_tile(int kc, const float* a_panel, const float* base, const int* offsets, float* c, std::ptrdiff_t ldc,
                 int mr, int nr, bool accumulate);

// The direct convolution (stride 1 along rows): a kDirectMr x kDirectNr tile of output
// channels x pixels of one output row, over all K taps, reading B straight from the
// input: tap kk's row starts at base + offsets[kk] (kDirectNr floats are read, whatever
// nr is). No packing, so it suits layers whose few output channels would reuse a packed
// patch block only once or twice (the neck and heads). 24 zmm accumulators on AVX-512.
inline constexpr int kDirectMr = 8;
inline constexpr int kDirectNr = 48;

struct DirectA {  // kDirectMr-row panels, each k x kDirectMr floats (zero rows past M)
  int m = 0, k = 0;
  std::vector<float> data;
  int panels() const { return (m + kDirectMr - 1) / kDirectMr; }
  const float* panel(int p) const { return data.data() + static_cast<std::size_t>(p) * k * kDirectMr; }
};
void pack_direct_a(const float* a, int m, int k, int lda, DirectA& out);

// C[mr x nr] = A panel * taps, epilogue applied (rows from row0 for the bias).
void direct_tile(int k, const float* a_panel, const float* base, const int* offsets, float* c, std::ptrdiff_t ldc,
                 int mr, int nr, const Epilogue& e, int row0);

// Which instruction set micro_tile and direct_tile use: the best this CPU has, unless forced (tests
// run every path).
enum class Isa { Avx512, Avx2, Sse2 };
Isa gemm_isa();
Isa gemm_isa_best();
void force_gemm_isa(Isa isa);  // throws std::invalid_argument if the CPU lacks it
const char* isa_name(Isa isa);

}  // namespace hoplan::kernels::detail
