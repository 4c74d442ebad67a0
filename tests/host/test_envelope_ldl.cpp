// The envelope LDL^T under the post-solver (host/solver/envelope_ldl.h) and its MA27 entry
// points: solutions against Eigen's dense LU, inertia against Eigen's eigenvalues, on
// random saddle-point (KKT) systems given in shuffled, split, either-triangle triplets;
// closed-form cases for the 2x2 pivots, singular columns and the ordering.
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <vector>

#include "host/solver/envelope_ldl.h"
#include "host/solver/ma27_shim.h"

namespace hoplan::solver::ldl {
namespace {

struct Triplets {
  int n = 0;
  std::vector<int> rows, cols;  // 1-based
  std::vector<double> values;
  Eigen::MatrixXd dense() const {
    Eigen::MatrixXd a = Eigen::MatrixXd::Zero(n, n);
    for (std::size_t e = 0; e < rows.size(); ++e) {
      a(rows[e] - 1, cols[e] - 1) += values[e];
      if (rows[e] != cols[e]) a(cols[e] - 1, rows[e] - 1) += values[e];
    }
    return a;
  }
};

// A KKT matrix [H J^T; J -delta I] with a sparse, possibly indefinite H (a chain of
// couplings like the knots', plus random ones) and a sparse J, its rows and columns
// shuffled; each entry listed in a random triangle, some split into two summed parts,
// diagonal entries listed even where zero (Ipopt lists the structure, not the values).
Triplets random_kkt(std::mt19937& rng, int nx, int nc, double delta) {
  std::uniform_real_distribution<double> u(-1, 1);
  std::uniform_int_distribution<int> pick_x(0, nx - 1);
  const int n = nx + nc;
  std::vector<int> shuffle(static_cast<std::size_t>(n));
  std::iota(shuffle.begin(), shuffle.end(), 0);
  std::shuffle(shuffle.begin(), shuffle.end(), rng);
  Triplets t;
  t.n = n;
  auto add = [&](int i, int j, double v) {
    int r = shuffle[static_cast<std::size_t>(i)] + 1, c = shuffle[static_cast<std::size_t>(j)] + 1;
    if (rng() % 2) std::swap(r, c);
    if (rng() % 4 == 0) {
      t.rows.push_back(r), t.cols.push_back(c), t.values.push_back(0.25 * v);
      v *= 0.75;
    }
    t.rows.push_back(r), t.cols.push_back(c), t.values.push_back(v);
  };
  for (int i = 0; i < nx; ++i) add(i, i, u(rng) * (rng() % 3 == 0 ? 1e-3 : 3.0));
  for (int i = 0; i + 1 < nx; ++i) add(i + 1, i, u(rng));
  for (int e = 0; e < nx / 3; ++e) {
    const int i = pick_x(rng), j = pick_x(rng);
    if (i != j) add(std::max(i, j), std::min(i, j), u(rng));
  }
  for (int c = 0; c < nc; ++c) {
    add(nx + c, nx + c, -delta);
    // Each constraint couples two or three nearby variables (the dynamics' pattern).
    const int base = std::min(nx - 3, c * nx / std::max(nc, 1));
    for (int k = 0; k < 3; ++k)
      if (k < 2 || rng() % 2) add(nx + c, std::max(0, base) + k, u(rng) + (k == 0 ? 2.0 : 0.0));
  }
  return t;
}

struct Solved {
  FactorInfo info;
  std::vector<double> x;
};

Solved factor_and_solve(const Triplets& t, const std::vector<double>& b, double alpha) {
  const int n = t.n;
  std::vector<int> position(static_cast<std::size_t>(n)), work(4 * static_cast<std::size_t>(n) + 2 * t.rows.size() + 1);
  EXPECT_TRUE(order_rows(n, t.rows, t.cols, position, work));
  // Garbage in the arrays first: only the envelope may be read, and it is zeroed as it grows.
  std::vector<double> packed(packed_size(n), std::nan(""));
  std::vector<int> last(static_cast<std::size_t>(n), -7), pivot(static_cast<std::size_t>(n), -7), clean(static_cast<std::size_t>(n), 1 << 30);
  const Factor f{n, packed.data(), last.data(), pivot.data(), position.data()};
  Solved s;
  s.info = factor(f, t.rows, t.cols, t.values.data(), alpha, clean.data());
  s.x = b;
  std::vector<double> w(static_cast<std::size_t>(n));
  if (!s.info.singular) solve(f, s.x.data(), w.data());
  return s;
}

int negative_eigenvalues(const Eigen::MatrixXd& a, double* smallest) {
  const Eigen::VectorXd ev = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(a).eigenvalues();
  *smallest = ev.cwiseAbs().minCoeff() / std::max(1e-300, ev.cwiseAbs().maxCoeff());
  return static_cast<int>((ev.array() < 0).count());
}

TEST(EnvelopeLdl, SolvesRandomKktSystemsAndCountsTheirInertia) {
  std::mt19937 rng(2024);
  int checked_inertia = 0, with_two_by_two = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const int nx = 4 + static_cast<int>(rng() % 90);
    const int nc = static_cast<int>(rng() % static_cast<unsigned>(nx));
    const double delta = trial % 3 == 0 ? 1e-8 : 0.0;
    const double alpha = trial % 2 == 0 ? 1e-6 : 0.5;
    const Triplets t = random_kkt(rng, nx, nc, delta);
    const Eigen::MatrixXd a = t.dense();
    Eigen::VectorXd b = Eigen::VectorXd::Random(t.n);
    const Solved s = factor_and_solve(t, {b.data(), b.data() + t.n}, alpha);
    double smallest = 0;
    const int negative = negative_eigenvalues(a, &smallest);
    if (smallest < 1e-10) continue;  // (nearly) singular: neither the inertia nor x is defined
    ASSERT_FALSE(s.info.singular) << "trial " << trial;
    const Eigen::Map<const Eigen::VectorXd> x(s.x.data(), t.n);
    const double residual = (a * x - b).norm() / (a.norm() * x.norm() + b.norm());
    // Backward error: threshold pivoting at 1e-6 allows growth, as MA27's and MUMPS' do.
    EXPECT_LT(residual, alpha > 0.1 ? 1e-13 : 1e-9) << "trial " << trial << " n " << t.n;
    EXPECT_EQ(s.info.negative, negative) << "trial " << trial;
    ++checked_inertia;
    with_two_by_two += s.info.two_by_two > 0;
  }
  EXPECT_GT(checked_inertia, 250);
  EXPECT_GT(with_two_by_two, 100);  // the zero diagonals of the constraint rows pair up
}

TEST(EnvelopeLdl, AZeroDiagonalPairsWithItsNeighbourInATwoByTwoBlock) {
  // [[0, 2], [2, 0]]: eigenvalues +2 and -2; x = (b2 / 2, b1 / 2).
  const Triplets t{2, {1, 2, 2}, {1, 1, 2}, {0.0, 2.0, 0.0}};
  const Solved s = factor_and_solve(t, {3.0, 5.0}, 1e-6);
  ASSERT_FALSE(s.info.singular);
  EXPECT_EQ(s.info.two_by_two, 1);
  EXPECT_EQ(s.info.negative, 1);
  EXPECT_DOUBLE_EQ(s.x[0], 2.5);
  EXPECT_DOUBLE_EQ(s.x[1], 1.5);
}

TEST(EnvelopeLdl, AZeroColumnIsSingularWithTheRankBeforeIt) {
  // diag(4, 0, 1) with no off-diagonal entry: the zero column is met after at most one
  // other (the order decides which), and reported instead of divided by.
  const Triplets t{3, {1, 2, 3}, {1, 2, 3}, {4.0, 0.0, 1.0}};
  const Solved s = factor_and_solve(t, {1.0, 1.0, 1.0}, 0.1);
  EXPECT_TRUE(s.info.singular);
  EXPECT_LT(s.info.rank, 3);
}

TEST(EnvelopeLdl, TheOrderMakesAShuffledChainABand) {
  // A path graph listed in shuffled labels: Cuthill-McKee from an end puts neighbours
  // next to each other (bandwidth 1), and the factor then does n - 1 updates.
  std::mt19937 rng(3);
  const int n = 200;
  std::vector<int> label(n);
  std::iota(label.begin(), label.end(), 1);
  std::shuffle(label.begin(), label.end(), rng);
  Triplets t;
  t.n = n;
  for (int i = 0; i < n; ++i) {
    t.rows.push_back(label[i]), t.cols.push_back(label[i]), t.values.push_back(4.0);
    if (i + 1 < n) t.rows.push_back(label[i + 1]), t.cols.push_back(label[i]), t.values.push_back(1.0);
  }
  std::vector<int> position(n), work(4 * n + 2 * t.rows.size() + 1);
  ASSERT_TRUE(order_rows(n, t.rows, t.cols, position, work));
  for (int i = 0; i + 1 < n; ++i) EXPECT_EQ(std::abs(position[label[i] - 1] - position[label[i + 1] - 1]), 1) << i;
  std::vector<int> sorted = position;
  std::sort(sorted.begin(), sorted.end());
  for (int i = 0; i < n; ++i) ASSERT_EQ(sorted[i], i);  // a permutation
  const Solved s = factor_and_solve(t, std::vector<double>(n, 1.0), 0.1);
  EXPECT_EQ(s.info.updates, n - 1);
  EXPECT_EQ(s.info.negative, 0);
}

TEST(EnvelopeLdl, DisconnectedRowsAndBadIndicesInTheOrder) {
  // Two components and an isolated row: every row gets a place. An index outside 1..n
  // is refused.
  const Triplets t{5, {1, 2, 4, 5, 3}, {1, 1, 4, 4, 3}, {1, 1, 1, 1, 1}};
  std::vector<int> position(5, -1), work(4 * 5 + 2 * 5 + 1);
  ASSERT_TRUE(order_rows(5, t.rows, t.cols, position, work));
  std::vector<int> sorted = position;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(sorted, (std::vector<int>{0, 1, 2, 3, 4}));
  const std::vector<int> bad_rows{1, 6}, bad_cols{1, 1};
  EXPECT_FALSE(order_rows(5, bad_rows, bad_cols, position, work));
}

// MA27's four routines called as Ipopt 3.11's Ma27TSolverInterface calls them: the
// analysis with its oversized IW, work arrays sized from INFO(5) / INFO(6), values in the
// first NZ entries of A, one solve per right-hand side with W of MAXFRT doubles.
TEST(EnvelopeLdl, Ma27EntryPointsAsIpoptCallsThem) {
  std::mt19937 rng(77);
  for (int trial = 0; trial < 40; ++trial) {
    const Triplets t = random_kkt(rng, 10 + trial, 6 + trial / 2, 0.0);
    int n = t.n, nz = static_cast<int>(t.rows.size());
    int icntl[30], info[20], nsteps = 0, iflag = 0;
    double cntl[5], ops = 0;
    hoplan_ma27id(icntl, cntl);
    int liw = 2 * (2 * nz + 3 * n + 1);
    std::vector<int> iw(static_cast<std::size_t>(liw)), ikeep(3 * static_cast<std::size_t>(n)), iw1(2 * static_cast<std::size_t>(n));
    hoplan_ma27ad(&n, &nz, t.rows.data(), t.cols.data(), iw.data(), &liw, ikeep.data(), iw1.data(), &nsteps, &iflag, icntl, cntl, info, &ops);
    ASSERT_EQ(info[0], 0);
    int la = std::max(nz, info[4]);
    liw = info[5];
    std::vector<double> a(static_cast<std::size_t>(la));
    iw.assign(static_cast<std::size_t>(liw), 0);
    // Too small an A first: -4 and the size needed, as Ipopt expects to grow it.
    int small = la - 1, maxfrt = 0;
    std::copy(t.values.begin(), t.values.end(), a.begin());
    hoplan_ma27bd(&n, &nz, t.rows.data(), t.cols.data(), a.data(), &small, iw.data(), &liw, ikeep.data(), &nsteps, &maxfrt, iw1.data(),
                  icntl, cntl, info);
    ASSERT_EQ(info[0], -4);
    ASSERT_EQ(info[1], la);
    cntl[0] = 1e-6;
    hoplan_ma27bd(&n, &nz, t.rows.data(), t.cols.data(), a.data(), &la, iw.data(), &liw, ikeep.data(), &nsteps, &maxfrt, iw1.data(), icntl,
                  cntl, info);
    const Eigen::MatrixXd dense = t.dense();
    double smallest = 0;
    const int negative = negative_eigenvalues(dense, &smallest);
    if (smallest < 1e-10) continue;
    ASSERT_EQ(info[0], 0) << "trial " << trial;
    EXPECT_EQ(info[14], negative) << "trial " << trial;
    for (int rhs = 0; rhs < 2; ++rhs) {
      Eigen::VectorXd b = Eigen::VectorXd::Random(n), x = b;
      std::vector<double> w(static_cast<std::size_t>(maxfrt));
      std::vector<int> iw1_solve(static_cast<std::size_t>(nsteps));
      hoplan_ma27cd(&n, a.data(), &la, iw.data(), &liw, w.data(), &maxfrt, x.data(), iw1_solve.data(), &nsteps, icntl, cntl);
      EXPECT_LT((dense * x - b).norm() / (dense.norm() * x.norm() + b.norm()), 1e-9) << "trial " << trial;
    }
  }
}

}  // namespace
}  // namespace hoplan::solver::ldl
