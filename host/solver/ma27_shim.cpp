#include "host/solver/ma27_shim.h"

#include "host/solver/envelope_ldl.h"

#include <HSLLoader.h>

#include <algorithm>
#include <mutex>
#include <span>

namespace hoplan::solver {

namespace {

// IW's layout after MA27BD: n, nz (A's values come first, the factor after them), then
// position, last and pivot, n ints each.
constexpr int kHeader = 2;
int needed_iw(int n) { return kHeader + 3 * n; }
long long needed_a(int n, int nz) { return static_cast<long long>(nz) + static_cast<long long>(ldl::packed_size(n)); }

ldl::Factor factor_view(int n, int nz, double* a, int* iw) {
  return {n, a + nz, iw + kHeader + n, iw + kHeader + 2 * n, iw + kHeader};
}

}  // namespace

extern "C" {

void hoplan_ma27id(int* icntl, double* cntl) {
  std::fill(icntl, icntl + 30, 0);
  std::fill(cntl, cntl + 5, 0.0);
  cntl[0] = 0.1;  // pivot threshold (MA27's default; Ipopt sets its own before each factorisation)
}

void hoplan_ma27ad(int* n, int* nz, const int* irn, const int* icn, int* iw, int* liw, int* ikeep, int* iw1, int* nsteps,
                   int* iflag, int* /*icntl*/, double* /*cntl*/, int* info, double* ops) {
  std::fill(info, info + 20, 0);
  const int N = *n, NZ = *nz;
  (void)iflag;  // 0: choose the order (the only mode Ipopt uses)
  // Scratch for the ordering: IW holds 2 * (2 NZ + 3 N + 1) ints when Ipopt calls, more
  // than the 4 N + 2 NZ + 1 it needs; IW1 (2 N) is not needed.
  (void)iw1;
  const std::size_t work = 4 * static_cast<std::size_t>(N) + 2 * static_cast<std::size_t>(NZ) + 1;
  if (N <= 0 || NZ < 0 || static_cast<std::size_t>(*liw) < work) {
    info[0] = -3;
    info[1] = static_cast<int>(work);
    return;
  }
  if (!ldl::order_rows(N, {irn, static_cast<std::size_t>(NZ)}, {icn, static_cast<std::size_t>(NZ)}, {ikeep, static_cast<std::size_t>(N)},
                       {iw, work})) {
    info[0] = -1;  // an index outside 1..N (MA27 would skip it with a warning; Ipopt stops on any)
    return;
  }
  *nsteps = N;
  const long long la = needed_a(N, NZ);
  info[4] = static_cast<int>(la);
  info[5] = needed_iw(N);
  *ops = 0.5 * static_cast<double>(la);
}

void hoplan_ma27bd(int* n, int* nz, const int* irn, const int* icn, double* a, int* la, int* iw, int* liw, int* ikeep,
                   int* /*nsteps*/, int* maxfrt, int* iw1, int* /*icntl*/, double* cntl, int* info) {
  std::fill(info, info + 20, 0);
  const int N = *n, NZ = *nz;
  if (*liw < needed_iw(N)) {
    info[0] = -3;
    info[1] = needed_iw(N);
    return;
  }
  if (*la < needed_a(N, NZ)) {
    info[0] = -4;
    info[1] = static_cast<int>(needed_a(N, NZ));
    return;
  }
  iw[0] = N;
  iw[1] = NZ;
  std::copy(ikeep, ikeep + N, iw + kHeader);
  const ldl::Factor f = factor_view(N, NZ, a, iw);
  // IW1 (2 N ints, Ipopt's scratch for this call) keeps each column's zeroed rows.
  const ldl::FactorInfo r =
      ldl::factor(f, {irn, static_cast<std::size_t>(NZ)}, {icn, static_cast<std::size_t>(NZ)}, a, cntl[0], iw1);
  *maxfrt = N;  // MA27CD's W: the permuted right-hand side
  if (r.singular) {
    info[0] = 3;
    info[1] = r.rank;
    return;
  }
  info[14] = r.negative;
}

void hoplan_ma27cd(int* /*n*/, double* a, int* /*la*/, int* iw, int* /*liw*/, double* w, int* /*maxfrt*/, double* rhs, int* /*iw1*/,
                   int* /*nsteps*/, int* /*icntl*/, double* /*cntl*/) {
  const ldl::Factor f = factor_view(iw[0], iw[1], a, iw);
  ldl::solve(f, rhs, w);
}

}  // extern "C"

void install_envelope_ldl_as_ma27() {
  static std::once_flag once;
  std::call_once(once, [] { LSL_setMA27(hoplan_ma27ad, hoplan_ma27bd, hoplan_ma27cd, hoplan_ma27id); });
}

}  // namespace hoplan::solver
