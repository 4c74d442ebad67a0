#include "host/solver/envelope_ldl.h"

#include <algorithm>
#include <cmath>
#include <utility>

namespace hoplan::solver::ldl {

namespace {

// The row pattern as adjacency lists (off-diagonal entries, both directions) in `work`.
struct Graph {
  int n;
  const int* start;  // n + 1
  const int* adj;
  int degree(int i) const { return start[i + 1] - start[i]; }
};

// Breadth-first levels from `root` over the unplaced rows of its component. The visited
// rows land in queue[0..count); returns the number of levels, and the first row of the last.
struct Levels {
  int count = 0;
  int depth = 0;
  int last_level_begin = 0;
};

Levels bfs(const Graph& g, int root, int* queue, int* mark, int stamp) {
  Levels lv;
  queue[lv.count++] = root;
  mark[root] = stamp;
  int begin = 0;
  while (begin < lv.count) {
    const int end = lv.count;
    lv.last_level_begin = begin;
    ++lv.depth;
    for (int q = begin; q < end; ++q)
      for (int e = g.start[queue[q]]; e < g.start[queue[q] + 1]; ++e)
        if (const int j = g.adj[e]; mark[j] != stamp && mark[j] >= 0) {
          mark[j] = stamp;
          queue[lv.count++] = j;
        }
    begin = end;
  }
  return lv;
}

}  // namespace

bool order_rows(int n, std::span<const int> rows, std::span<const int> cols, std::span<int> position, std::span<int> work) {
  if (n <= 0 || rows.size() != cols.size() || position.size() < static_cast<std::size_t>(n) ||
      work.size() < 4 * static_cast<std::size_t>(n) + 2 * rows.size() + 1)
    return false;
  for (std::size_t e = 0; e < rows.size(); ++e)
    if (rows[e] < 1 || rows[e] > n || cols[e] < 1 || cols[e] > n) return false;
  int* start = work.data();
  int* adj = start + n + 1;
  int* queue = adj + 2 * rows.size();
  int* mark = queue + n;    // > 0: the stamp of the last search to reach it; -1: placed
  int* order = mark + n;    // Cuthill-McKee order
  // Adjacency lists: counts, their running sums (each list's end), then filled from the
  // end of each list down, which leaves start[i] at the list's beginning.
  std::fill(start, start + n + 1, 0);
  for (std::size_t e = 0; e < rows.size(); ++e)
    if (rows[e] != cols[e]) {
      ++start[rows[e] - 1];
      ++start[cols[e] - 1];
    }
  for (int i = 1; i < n; ++i) start[i] += start[i - 1];
  start[n] = start[n - 1];
  for (std::size_t e = 0; e < rows.size(); ++e)
    if (rows[e] != cols[e]) {
      const int r = rows[e] - 1, c = cols[e] - 1;
      adj[--start[r]] = c;
      adj[--start[c]] = r;
    }
  const Graph g{n, start, adj};
  std::fill(mark, mark + n, 0);
  int stamp = 0, placed = 0;
  while (placed < n) {
    // A start for the next component: its row of least degree, then farther out while the
    // level structure deepens (George and Liu's pseudo-peripheral row).
    int root = -1;
    for (int i = 0; i < n; ++i)
      if (mark[i] >= 0 && (root < 0 || g.degree(i) < g.degree(root))) root = i;
    Levels lv = bfs(g, root, queue, mark, ++stamp);
    for (int tries = 0; tries < 8; ++tries) {
      int candidate = queue[lv.last_level_begin];
      for (int q = lv.last_level_begin; q < lv.count; ++q)
        if (g.degree(queue[q]) < g.degree(candidate)) candidate = queue[q];
      const Levels next = bfs(g, candidate, queue, mark, ++stamp);
      if (next.depth <= lv.depth) break;
      root = candidate;
      lv = next;
    }
    // Cuthill-McKee from the root: each row's unplaced neighbours by increasing degree.
    int head = placed, tail = placed;
    order[tail++] = root;
    mark[root] = -1;
    while (head < tail) {
      const int i = order[head++];
      const int first = tail;
      for (int e = g.start[i]; e < g.start[i + 1]; ++e)
        if (const int j = g.adj[e]; mark[j] >= 0) {
          mark[j] = -1;
          order[tail++] = j;
        }
      std::stable_sort(order + first, order + tail, [&](int a, int b) { return g.degree(a) < g.degree(b); });
    }
    placed = tail;
  }
  for (int p = 0; p < n; ++p) position[static_cast<std::size_t>(order[p])] = n - 1 - p;
  return true;
}

namespace {

// The packed lower triangle with each column's envelope: rows past `clean[j]` hold
// whatever the array held before and are zeroed only when the envelope reaches them.
struct Packed {
  int n;
  double* a;
  int* last;
  int* clean;
  std::size_t column(int j) const {
    return static_cast<std::size_t>(j) * static_cast<std::size_t>(n) - static_cast<std::size_t>(j) * static_cast<std::size_t>(j - 1) / 2;
  }
  double& at(int i, int j) const { return a[column(j) + static_cast<std::size_t>(i - j)]; }
  double* col(int j) const { return a + column(j) - static_cast<std::size_t>(j); }  // col(j)[i] == at(i, j)
  // Grows column j's envelope to row `row`, zeroing what it newly covers.
  void reach(int j, int row) const {
    if (row > clean[j]) {
      std::fill(col(j) + clean[j] + 1, col(j) + row + 1, 0.0);
      clean[j] = row;
    }
    last[j] = std::max(last[j], row);
  }
};

// Symmetric interchange of rows and columns p < r of the active part (rows and columns
// >= k); the finished columns before k keep their rows (replayed by solve).
void interchange(const Packed& m, int k, int p, int r) {
  const int reach = std::max({m.last[p], m.last[r], r});
  m.reach(p, reach);
  m.reach(r, reach);
  for (int j = p + 1; j < r; ++j) m.reach(j, r);
  for (int j = k; j < p; ++j) std::swap(m.at(p, j), m.at(r, j));  // the 2x2 block's first column
  std::swap(m.at(p, p), m.at(r, r));
  for (int j = p + 1; j < r; ++j) std::swap(m.at(j, p), m.at(r, j));
  for (int i = r + 1; i <= reach; ++i) std::swap(m.at(i, p), m.at(i, r));
}

}  // namespace

FactorInfo factor(const Factor& f, std::span<const int> rows, std::span<const int> cols, const double* values, double alpha,
                  int* clean) {
  const int n = f.n;
  const Packed m{n, f.packed, f.last, clean};
  alpha = std::clamp(alpha, 1e-12, (1.0 + std::sqrt(17.0)) / 8.0);
  for (int j = 0; j < n; ++j) {
    f.last[j] = j;
    clean[j] = j - 1;
    m.reach(j, j);
  }
  for (std::size_t e = 0; e < rows.size(); ++e) {
    int i = f.position[rows[e] - 1], j = f.position[cols[e] - 1];
    if (i < j) std::swap(i, j);
    m.reach(j, i);
    m.at(i, j) += values[e];
  }
  FactorInfo info;
  constexpr double kZero = 1e-300;
  int k = 0;
  while (k < n) {
    // Bunch-Kaufman's choice with threshold alpha.
    const double* ck = m.col(k);
    double lambda = 0.0;
    int r = k;
    for (int i = k + 1; i <= m.last[k]; ++i)
      if (std::abs(ck[i]) > lambda) lambda = std::abs(ck[i]), r = i;
    const double akk = std::abs(ck[k]);
    if (std::max(akk, lambda) <= kZero) {
      info.singular = true;
      info.rank = k;
      return info;
    }
    int size = 1;
    if (akk < alpha * lambda) {
      // sigma: the largest entry of row and column r in the active part, off its diagonal.
      double sigma = 0.0;
      for (int j = k; j < r; ++j)
        if (m.last[j] >= r) sigma = std::max(sigma, std::abs(m.at(r, j)));
      for (int i = r + 1; i <= m.last[r]; ++i) sigma = std::max(sigma, std::abs(m.at(i, r)));
      if (akk * sigma >= alpha * lambda * lambda) {
        f.pivot[k] = k;
      } else if (std::abs(m.at(r, r)) >= alpha * sigma) {
        interchange(m, k, k, r);
        f.pivot[k] = r;
      } else {
        if (r != k + 1) interchange(m, k, k + 1, r);
        f.pivot[k] = f.pivot[k + 1] = -(r + 1);
        size = 2;
      }
    } else {
      f.pivot[k] = k;
    }
    if (size == 1) {
      double* c = m.col(k);
      const double d = c[k];
      const int end = m.last[k];
      if (d < 0) ++info.negative;
      for (int j = k + 1; j <= end; ++j) {
        const double wj = c[j];
        if (wj == 0.0) continue;  // no fill in column j
        m.reach(j, end);
        const double s = wj / d;
        double* cj = m.col(j);
        for (int i = j; i <= end; ++i) cj[i] -= s * c[i];
        info.updates += end - j + 1;
      }
      const double inv = 1.0 / d;
      for (int i = k + 1; i <= end; ++i) c[i] *= inv;
      k += 1;
    } else {
      const int end = std::max(m.last[k], m.last[k + 1]);
      m.reach(k, end);
      m.reach(k + 1, end);
      double* c1 = m.col(k);
      double* c2 = m.col(k + 1);
      const double d11 = c1[k], d21 = c1[k + 1], d22 = c2[k + 1];
      const double det = d11 * d22 - d21 * d21;
      if (det < 0) {
        ++info.negative;
      } else if (d11 + d22 < 0) {
        info.negative += 2;
      }
      ++info.two_by_two;
      // L's two columns (W D^-1) overwrite W once the trailing update has used W.
      for (int j = k + 2; j <= end; ++j) {
        const double w1 = c1[j], w2 = c2[j];
        if (w1 == 0.0 && w2 == 0.0) continue;
        m.reach(j, end);
        const double l1 = (d22 * w1 - d21 * w2) / det, l2 = (d11 * w2 - d21 * w1) / det;
        double* cj = m.col(j);
        for (int i = j; i <= end; ++i) cj[i] -= l1 * c1[i] + l2 * c2[i];
        info.updates += 2 * (end - j + 1);
      }
      for (int i = k + 2; i <= end; ++i) {
        const double w1 = c1[i], w2 = c2[i];
        c1[i] = (d22 * w1 - d21 * w2) / det;
        c2[i] = (d11 * w2 - d21 * w1) / det;
      }
      k += 2;
    }
  }
  info.rank = n;
  return info;
}

void solve(const Factor& f, double* b, double* work) {
  const int n = f.n;
  const Packed m{n, f.packed, f.last, nullptr};
  double* x = work;
  for (int i = 0; i < n; ++i) x[f.position[i]] = b[i];
  // x <- (P L)^-1 x, block by block as the factorisation went.
  for (int k = 0; k < n;) {
    if (f.pivot[k] >= 0) {
      if (f.pivot[k] != k) std::swap(x[k], x[f.pivot[k]]);
      const double* c = m.col(k);
      const double xk = x[k];
      for (int i = k + 1; i <= f.last[k]; ++i) x[i] -= c[i] * xk;
      k += 1;
    } else {
      const int r = -f.pivot[k] - 1;
      if (r != k + 1) std::swap(x[k + 1], x[r]);
      const double* c1 = m.col(k);
      const double* c2 = m.col(k + 1);
      const double x1 = x[k], x2 = x[k + 1];
      for (int i = k + 2; i <= f.last[k]; ++i) x[i] -= c1[i] * x1 + c2[i] * x2;
      k += 2;
    }
  }
  // x <- D^-1 x.
  for (int k = 0; k < n;) {
    if (f.pivot[k] >= 0) {
      x[k] /= m.at(k, k);
      k += 1;
    } else {
      const double d11 = m.at(k, k), d21 = m.at(k + 1, k), d22 = m.at(k + 1, k + 1);
      const double det = d11 * d22 - d21 * d21;
      const double x1 = x[k], x2 = x[k + 1];
      x[k] = (d22 * x1 - d21 * x2) / det;
      x[k + 1] = (d11 * x2 - d21 * x1) / det;
      k += 2;
    }
  }
  // x <- (P L)^-T x, backwards.
  for (int k = n - 1; k >= 0;) {
    if (f.pivot[k] >= 0) {
      const double* c = m.col(k);
      double s = x[k];
      for (int i = k + 1; i <= f.last[k]; ++i) s -= c[i] * x[i];
      x[k] = s;
      if (f.pivot[k] != k) std::swap(x[k], x[f.pivot[k]]);
      k -= 1;
    } else {
      const int j = k - 1;  // the block is (j, k)
      const int r = -f.pivot[k] - 1;
      const double* c1 = m.col(j);
      const double* c2 = m.col(k);
      double s1 = x[j], s2 = x[k];
      for (int i = k + 1; i <= f.last[j]; ++i) {
        s1 -= c1[i] * x[i];
        s2 -= c2[i] * x[i];
      }
      x[j] = s1;
      x[k] = s2;
      if (r != k) std::swap(x[k], x[r]);
      k -= 2;
    }
  }
  for (int i = 0; i < n; ++i) b[i] = x[f.position[i]];
}

}  // namespace hoplan::solver::ldl
