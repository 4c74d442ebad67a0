#pragma once
// A symmetric indefinite LDL^T for the post-solver's KKT systems (about 230 rows, a few
// hundred nonzeros, a chain of knots), plugged into Ipopt in MUMPS' place (ma27_shim.h).
//
// The rows are ordered by reverse Cuthill-McKee, which makes the chain a narrow band; the
// factor is kept in a packed lower triangle of which only each column's envelope (its
// diagonal down to the last row that can be nonzero) is ever written or read. Pivots are
// Bunch-Kaufman's 1x1 and 2x2 with a threshold alpha: a diagonal pivot is taken while it is
// at least alpha times its column's largest entry, as MA27's and MUMPS' threshold pivoting
// do, so with Ipopt's small thresholds the band mostly stays as ordered, and a zero diagonal
// (a constraint row without regularisation) pairs with its largest neighbour in a 2x2 block
// whose determinant is at least (1 - alpha^2) times that entry squared. Interchanges are
// recorded, not applied to the finished columns (LAPACK's sytrf convention), and replayed
// by `solve`.
//
// Every function works on storage its caller owns (Ipopt's MA27 work arrays), so the
// factor needs no allocation and no state outside those arrays.

#include <cstddef>
#include <span>

namespace hoplan::solver::ldl {

// Packed lower-triangle storage: column j holds rows j..n-1.
inline std::size_t packed_size(int n) { return static_cast<std::size_t>(n) * static_cast<std::size_t>(n + 1) / 2; }

// The position of each row in the elimination order, from the pattern of a symmetric
// matrix given as 1-based triplets (either triangle, repeats allowed): reverse
// Cuthill-McKee, component by component, each started from a pseudo-peripheral row.
// `work` holds at least 4 * n + 2 * rows.size() + 1 ints. False if an index is outside
// 1..n (nothing is written to `position` then).
bool order_rows(int n, std::span<const int> rows, std::span<const int> cols, std::span<int> position, std::span<int> work);

// Views of the factor's arrays (each n long except `packed`, packed_size(n)).
struct Factor {
  int n = 0;
  double* packed = nullptr;   // D's blocks on the diagonal (and below it for 2x2), L below
  int* last = nullptr;        // per column: the last row of its envelope
  int* pivot = nullptr;       // k: 1x1, no interchange; r != k: 1x1 after k <-> r;
                              // -(r + 1) in both columns of a 2x2 block after k + 1 <-> r
  const int* position = nullptr;  // row i of the input is row position[i] of the factor
};

struct FactorInfo {
  bool singular = false;  // a column was zero (within 1e-300) when its turn came
  int rank = 0;           // columns factored before that
  int negative = 0;       // negative eigenvalues of D (A's inertia, when not singular)
  int two_by_two = 0;     // 2x2 blocks taken
  long long updates = 0;  // multiply-adds of the trailing updates
};

// Factors A (1-based triplets, repeats summed) as P L D L^T P^T. `alpha` is the pivot
// threshold, clipped to [1e-12, (1 + sqrt 17) / 8]; `clean` is n ints of scratch.
FactorInfo factor(const Factor& f, std::span<const int> rows, std::span<const int> cols, const double* values, double alpha,
                  int* clean);

// Solves A x = b in place (b in the input's row order); `work` holds n doubles.
void solve(const Factor& f, double* b, double* work);

}  // namespace hoplan::solver::ldl
