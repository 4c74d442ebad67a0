#include "host/solver/post_solver.h"

#include "host/solver/ma27_shim.h"

#include <IpIpoptApplication.hpp>
#include <IpTNLP.hpp>
#include <IpUtils.hpp>

#include <malloc.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>
#include <map>
#include <numbers>

namespace hoplan::solver {

const char* to_string(Status s) {
  switch (s) {
    case Status::Solved: return "solved";
    case Status::Acceptable: return "acceptable";
    case Status::BestIterate: return "best_iterate";
    case Status::Fallback: return "fallback";
    case Status::InvalidInput: return "invalid_input";
  }
  return "?";
}

const char* to_string(LinearSolver s) { return s == LinearSolver::Envelope ? "envelope" : "mumps"; }

namespace {

using Ipopt::Index;
using Ipopt::Number;

// Upper speed bound of knot k: the limit, or, when the ego starts above it, the speed
// reachable by braking at the limit (so the problem stays feasible).
double speed_bound(const Problem& p, int k) {
  return std::max(p.bounds.speed, p.initial.speed - p.bounds.acceleration * k * p.dt);
}

// Variable layout: states (x, y, psi, v) of knots 0..T, then controls (kappa, a) 0..T-1.
struct Layout {
  int steps;
  int x(int k) const { return 4 * k; }
  int y(int k) const { return 4 * k + 1; }
  int psi(int k) const { return 4 * k + 2; }
  int v(int k) const { return 4 * k + 3; }
  int kappa(int k) const { return 4 * (steps + 1) + 2 * k; }
  int a(int k) const { return 4 * (steps + 1) + 2 * k + 1; }
  int variables() const { return 6 * steps + 4; }
  int constraints() const { return 6 * steps; }  // 4T dynamics, T yaw rate, T lateral accel
};

std::vector<double> pack(const Layout& l, const Trajectory& t) {
  std::vector<double> z(static_cast<std::size_t>(l.variables()));
  for (int k = 0; k <= l.steps; ++k) {
    const State& s = t.states[static_cast<std::size_t>(k)];
    z[l.x(k)] = s.x;
    z[l.y(k)] = s.y;
    z[l.psi(k)] = s.heading;
    z[l.v(k)] = s.speed;
  }
  for (int k = 0; k < l.steps; ++k) {
    z[l.kappa(k)] = t.controls[static_cast<std::size_t>(k)].first;
    z[l.a(k)] = t.controls[static_cast<std::size_t>(k)].second;
  }
  return z;
}

Trajectory unpack(const Layout& l, const double* z) {
  Trajectory t;
  for (int k = 0; k <= l.steps; ++k) t.states.push_back({z[l.x(k)], z[l.y(k)], z[l.psi(k)], z[l.v(k)]});
  for (int k = 0; k < l.steps; ++k) t.controls.emplace_back(z[l.kappa(k)], z[l.a(k)]);
  return t;
}

// The Gaussians' values phi (eq. 4-5) at one point z, one per (knot, side, point) in
// cost()'s order. Ipopt asks for the objective, its gradient and the Hessian at the same z
// (new_x false), and the exponentials are most of what the three cost: the first
// evaluation at a z keeps them, the others read them (the same values, so the same sums).
struct GaussianValues {
  std::vector<double> phi;
  bool valid = false;  // phi holds the values at the z of the last evaluation
};

// Objective value, gradient and Hessian (lower triangle through `hess(r, c, value)`),
// one place for all three so they cannot drift apart. With `gauss`, the Gaussians' values
// are read from it when valid, else computed and kept there.
template <typename Hess>
double cost(const Problem& p, const Layout& l, const double* z, double* grad, GaussianValues* gauss, Hess&& hess) {
  const Weights& w = p.weights;
  const double dt = p.dt;
  double f = 0.0;
  auto g = [&](int i, double v) {
    if (grad) grad[i] += v;
  };
  const bool read_phi = gauss && gauss->valid;
  std::size_t at = 0;  // the next point's slot in gauss->phi
  for (int k = 1; k <= l.steps; ++k) {
    const State& r = p.reference[static_cast<std::size_t>(k - 1)];
    const double dx = z[l.x(k)] - r.x, dy = z[l.y(k)] - r.y;
    const double dpsi = z[l.psi(k)] - r.heading;
    f += w.imitation * (dx * dx + dy * dy + w.heading * dpsi * dpsi);
    g(l.x(k), 2 * w.imitation * dx);
    g(l.y(k), 2 * w.imitation * dy);
    g(l.psi(k), 2 * w.imitation * w.heading * dpsi);
    hess(l.x(k), l.x(k), 2 * w.imitation);
    hess(l.y(k), l.y(k), 2 * w.imitation);
    hess(l.psi(k), l.psi(k), 2 * w.imitation * w.heading);
    // Collision (+) and heatmap (-) Gaussians at the rear axle p_k.
    for (int side = 0; side < 2; ++side) {
      const auto& pts = side == 0 ? p.collision[static_cast<std::size_t>(k - 1)] : p.heatmap[static_cast<std::size_t>(k - 1)];
      if (pts.empty()) continue;
      const double sigma = side == 0 ? w.sigma_collision : w.sigma_heatmap;
      // Normalised Gaussians, summed over the step's points (eq. 4-5).
      const double lambda = (side == 0 ? w.collision : -w.heatmap) / (2.0 * M_PI * sigma * sigma);
      const double inv_s2 = 1.0 / (sigma * sigma);
      for (const WeightedPoint& q : pts) {
        const double ex = z[l.x(k)] - q.x, ey = z[l.y(k)] - q.y;
        double phi;
        if (read_phi) {
          phi = gauss->phi[at++];
        } else {
          phi = lambda * q.weight * std::exp(-0.5 * (ex * ex + ey * ey) * inv_s2);
          if (gauss) gauss->phi[at++] = phi;
        }
        if (phi == 0.0) continue;
        f += phi;
        g(l.x(k), -phi * ex * inv_s2);
        g(l.y(k), -phi * ey * inv_s2);
        hess(l.x(k), l.x(k), phi * (ex * ex * inv_s2 - 1.0) * inv_s2);
        hess(l.y(k), l.x(k), phi * ex * ey * inv_s2 * inv_s2);
        hess(l.y(k), l.y(k), phi * (ey * ey * inv_s2 - 1.0) * inv_s2);
      }
    }
  }
  for (int k = 0; k < l.steps; ++k) {
    const double kap = z[l.kappa(k)], acc = z[l.a(k)], v = z[l.v(k)];
    f += w.curvature * kap * kap + w.acceleration * acc * acc;
    g(l.kappa(k), 2 * w.curvature * kap);
    g(l.a(k), 2 * w.acceleration * acc);
    hess(l.kappa(k), l.kappa(k), 2 * w.curvature);
    hess(l.a(k), l.a(k), 2 * w.acceleration);
    // Lateral acceleration v^2 kappa, squared.
    const double lat = v * v * kap;
    f += w.lateral_accel * lat * lat;
    g(l.v(k), w.lateral_accel * 4 * v * v * v * kap * kap);
    g(l.kappa(k), w.lateral_accel * 2 * v * v * v * v * kap);
    hess(l.v(k), l.v(k), w.lateral_accel * 12 * v * v * kap * kap);
    hess(l.kappa(k), l.v(k), w.lateral_accel * 8 * v * v * v * kap);
    hess(l.kappa(k), l.kappa(k), w.lateral_accel * 2 * v * v * v * v);
    if (k + 1 < l.steps) {  // jerk and curvature rate: differences of consecutive controls
      const double cj = w.jerk / (dt * dt), cr = w.curvature_rate / (dt * dt);
      const double da = z[l.a(k + 1)] - acc, dk = z[l.kappa(k + 1)] - kap;
      f += cj * da * da + cr * dk * dk;
      g(l.a(k + 1), 2 * cj * da);
      g(l.a(k), -2 * cj * da);
      g(l.kappa(k + 1), 2 * cr * dk);
      g(l.kappa(k), -2 * cr * dk);
      hess(l.a(k + 1), l.a(k + 1), 2 * cj);
      hess(l.a(k), l.a(k), 2 * cj);
      hess(l.a(k + 1), l.a(k), -2 * cj);
      hess(l.kappa(k + 1), l.kappa(k + 1), 2 * cr);
      hess(l.kappa(k), l.kappa(k), 2 * cr);
      hess(l.kappa(k + 1), l.kappa(k), -2 * cr);
    }
  }
  if (gauss) gauss->valid = true;
  return f;
}

// The number of Gaussians cost() evaluates: every collision and heatmap point of every knot.
std::size_t gaussian_count(const Problem& p) {
  std::size_t n = 0;
  for (const auto& pts : p.collision) n += pts.size();
  for (const auto& pts : p.heatmap) n += pts.size();
  return n;
}

class PostSolverNlp : public Ipopt::TNLP {
 public:
  // The problem of the next optimisation, from `start`. `p` is held by reference until the
  // next load. Returns whether Ipopt sees the same structure as the last problem loaded
  // (sizes, Hessian pattern, which variables and constraints are fixed or bounded on which
  // side): then Ipopt's objects built for that one can solve this one (ReOptimizeTNLP).
  bool load(const Problem& p, const Trajectory& start) {
    p_ = &p;
    const bool same_size = l_.steps == p.steps();
    l_ = Layout{p.steps()};
    start_ = pack(l_, start);
    // Hessian pattern: the union of every entry cost() and the constraints can touch.
    std::map<std::pair<int, int>, int> slots;
    auto add = [&](int r, int c) { slots.try_emplace({std::max(r, c), std::min(r, c)}, 0); };
    cost(p, l_, start_.data(), nullptr, nullptr, [&](int r, int c, double) { add(r, c); });
    gauss_.phi.resize(gaussian_count(p));
    gauss_.valid = false;
    for (int k = 0; k <= l_.steps; ++k) {
      add(l_.x(k), l_.x(k));
      add(l_.y(k), l_.x(k));
      add(l_.y(k), l_.y(k));
      add(l_.psi(k), l_.psi(k));
      add(l_.v(k), l_.psi(k));
      add(l_.v(k), l_.v(k));
    }
    for (int k = 0; k < l_.steps; ++k) add(l_.kappa(k), l_.v(k));
    int i = 0;
    for (auto& [rc, slot] : slots) slot = i++;
    const bool same_pattern = same_size && slots == slots_;
    slots_ = std::move(slots);
    // Hessian entries by (row, col) in one flat table: eval_h adds thousands of terms.
    const auto n = static_cast<std::size_t>(l_.variables());
    slot_of_.assign(n * n, -1);
    for (const auto& [rc, slot] : slots_) slot_of_[static_cast<std::size_t>(rc.first) * n + static_cast<std::size_t>(rc.second)] = slot;
    std::vector<signed char> kinds = bound_kinds();
    const bool same_bounds = kinds == bound_kinds_;
    bound_kinds_ = std::move(kinds);
    status_ = Ipopt::INTERNAL_ERROR;
    solution_.clear();
    objective_ = 0;
    iterations_ = 0;
    timed_out_ = false;
    return same_pattern && same_bounds;
  }

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac, Index& nnz_hess, IndexStyleEnum& style) override {
    n = l_.variables();
    m = l_.constraints();
    nnz_jac = 19 * l_.steps;  // per step: dynamics 4 + 4 + 4 + 3, yaw rate 2, lateral 2 (eval_jac_g)
    nnz_hess = static_cast<Index>(slots_.size());
    style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Index n, Number* xl, Number* xu, Index m, Number* gl, Number* gu) override {
    const double inf = 1e19;
    for (Index i = 0; i < n; ++i) {
      xl[i] = -inf;
      xu[i] = inf;
    }
    const State& s0 = p_->initial;
    const double fixed[4] = {s0.x, s0.y, s0.heading, s0.speed};
    for (int i = 0; i < 4; ++i) xl[i] = xu[i] = fixed[i];
    for (int k = 1; k <= l_.steps; ++k) {
      xl[l_.v(k)] = 0.0;
      xu[l_.v(k)] = speed_bound(*p_, k);
    }
    for (int k = 0; k < l_.steps; ++k) {
      xl[l_.kappa(k)] = -p_->bounds.curvature;
      xu[l_.kappa(k)] = p_->bounds.curvature;
      xl[l_.a(k)] = -p_->bounds.acceleration;
      xu[l_.a(k)] = p_->bounds.acceleration;
    }
    for (Index j = 0; j < 4 * l_.steps; ++j) gl[j] = gu[j] = 0.0;
    for (int k = 0; k < l_.steps; ++k) {
      gl[4 * l_.steps + k] = -p_->bounds.yaw_rate;
      gu[4 * l_.steps + k] = p_->bounds.yaw_rate;
      gl[5 * l_.steps + k] = -p_->bounds.lateral_accel;
      gu[5 * l_.steps + k] = p_->bounds.lateral_accel;
    }
    (void)m;
    return true;
  }

  bool get_starting_point(Index n, bool init_x, Number* x, bool init_z, Number*, Number*, Index, bool init_lambda,
                          Number*) override {
    if (!init_x || init_z || init_lambda) return false;
    std::copy(start_.begin(), start_.end(), x);
    (void)n;
    return true;
  }

  bool eval_f(Index, const Number* x, bool new_x, Number& f) override {
    saw(new_x);
    f = cost(*p_, l_, x, nullptr, &gauss_, [](int, int, double) {});
    return std::isfinite(f);
  }

  bool eval_grad_f(Index n, const Number* x, bool new_x, Number* grad) override {
    saw(new_x);
    std::fill(grad, grad + n, 0.0);
    cost(*p_, l_, x, grad, &gauss_, [](int, int, double) {});
    return true;
  }

  bool eval_g(Index, const Number* z, bool new_x, Index, Number* g) override {
    saw(new_x);
    const double dt = p_->dt;
    for (int k = 0; k < l_.steps; ++k) {
      const double psi = z[l_.psi(k)], v = z[l_.v(k)], kap = z[l_.kappa(k)];
      g[4 * k + 0] = z[l_.x(k + 1)] - z[l_.x(k)] - v * std::cos(psi) * dt;
      g[4 * k + 1] = z[l_.y(k + 1)] - z[l_.y(k)] - v * std::sin(psi) * dt;
      g[4 * k + 2] = z[l_.psi(k + 1)] - psi - v * kap * dt;
      g[4 * k + 3] = z[l_.v(k + 1)] - v - z[l_.a(k)] * dt;
      g[4 * l_.steps + k] = v * kap;
      g[5 * l_.steps + k] = v * v * kap;
    }
    return true;
  }

  bool eval_jac_g(Index, const Number* z, bool new_x, Index, Index, Index* rows, Index* cols, Number* values) override {
    saw(new_x);
    const double dt = p_->dt;
    int e = 0;
    auto put = [&](int r, int c, double v) {
      if (rows) {
        rows[e] = r;
        cols[e] = c;
      } else {
        values[e] = v;
      }
      ++e;
    };
    for (int k = 0; k < l_.steps; ++k) {
      const double psi = z ? z[l_.psi(k)] : 0, v = z ? z[l_.v(k)] : 0, kap = z ? z[l_.kappa(k)] : 0;
      const double c = std::cos(psi), s = std::sin(psi);
      put(4 * k, l_.x(k + 1), 1.0);
      put(4 * k, l_.x(k), -1.0);
      put(4 * k, l_.psi(k), v * s * dt);
      put(4 * k, l_.v(k), -c * dt);
      put(4 * k + 1, l_.y(k + 1), 1.0);
      put(4 * k + 1, l_.y(k), -1.0);
      put(4 * k + 1, l_.psi(k), -v * c * dt);
      put(4 * k + 1, l_.v(k), -s * dt);
      put(4 * k + 2, l_.psi(k + 1), 1.0);
      put(4 * k + 2, l_.psi(k), -1.0);
      put(4 * k + 2, l_.v(k), -kap * dt);
      put(4 * k + 2, l_.kappa(k), -v * dt);
      put(4 * k + 3, l_.v(k + 1), 1.0);
      put(4 * k + 3, l_.v(k), -1.0);
      put(4 * k + 3, l_.a(k), -dt);
      put(4 * l_.steps + k, l_.v(k), kap);
      put(4 * l_.steps + k, l_.kappa(k), v);
      put(5 * l_.steps + k, l_.v(k), 2 * v * kap);
      put(5 * l_.steps + k, l_.kappa(k), v * v);
    }
    return true;
  }

  bool eval_h(Index, const Number* z, bool new_x, Number obj_factor, Index, const Number* lambda, bool, Index, Index* rows,
              Index* cols, Number* values) override {
    saw(new_x);
    if (rows) {
      for (const auto& [rc, slot] : slots_) {
        rows[slot] = rc.first;
        cols[slot] = rc.second;
      }
      return true;
    }
    std::fill(values, values + slots_.size(), 0.0);
    const auto n = static_cast<std::size_t>(l_.variables());
    auto h = [&](int r, int c, double v) {
      values[slot_of_[static_cast<std::size_t>(std::max(r, c)) * n + static_cast<std::size_t>(std::min(r, c))]] += v;
    };
    cost(*p_, l_, z, nullptr, &gauss_, [&](int r, int c, double v) { h(r, c, obj_factor * v); });
    const double dt = p_->dt;
    for (int k = 0; k < l_.steps; ++k) {
      const double psi = z[l_.psi(k)], v = z[l_.v(k)], kap = z[l_.kappa(k)];
      const double c = std::cos(psi), s = std::sin(psi);
      const double lx = lambda[4 * k], ly = lambda[4 * k + 1], lp = lambda[4 * k + 2];
      const double lyaw = lambda[4 * l_.steps + k], llat = lambda[5 * l_.steps + k];
      // x: -v cos(psi) dt; y: -v sin(psi) dt; psi: -v kappa dt; yaw: v kappa; lat: v^2 kappa.
      h(l_.psi(k), l_.psi(k), lx * v * c * dt + ly * v * s * dt);
      h(l_.v(k), l_.psi(k), lx * s * dt - ly * c * dt);
      h(l_.kappa(k), l_.v(k), -lp * dt + lyaw + llat * 2 * v);
      h(l_.v(k), l_.v(k), llat * 2 * kap);
    }
    return true;
  }

  void finalize_solution(Ipopt::SolverReturn status, Index n, const Number* x, const Number*, const Number*, Index,
                         const Number*, const Number*, Number obj, const Ipopt::IpoptData*,
                         Ipopt::IpoptCalculatedQuantities*) override {
    status_ = status;
    solution_.assign(x, x + n);
    objective_ = obj;
  }

  bool intermediate_callback(Ipopt::AlgorithmMode, Index iter, Number, Number, Number, Number, Number, Number, Number,
                             Number, Index, const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    iterations_ = iter;
    // The time limit on this thread's CPU time: Ipopt's own max_cpu_time is the whole
    // process's, so with several workers (each planner on its own thread) the other
    // workers' network threads used up this solve's budget (a third of the judging suite's
    // steps fell back at --workers 2).
    if (thread_cpu_seconds() > cpu_deadline_) {
      timed_out_ = true;
      return false;
    }
    return true;
  }
  // Ipopt's new_x: z differs from the last evaluation's, so the kept Gaussians are stale.
  void saw(bool new_x) {
    if (new_x) gauss_.valid = false;
  }
  static double thread_cpu_seconds() {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
  }
  double cpu_deadline_ = INFINITY;
  bool timed_out_ = false;

  Ipopt::SolverReturn status_ = Ipopt::INTERNAL_ERROR;
  std::vector<double> solution_;
  double objective_ = 0;
  int iterations_ = 0;

 private:
  // How Ipopt sees each variable's and constraint's bounds: 0 free, 1 lower only, 2 upper
  // only, 3 both, 4 fixed (its structure depends on these).
  std::vector<signed char> bound_kinds() {
    const int n = l_.variables(), m = l_.constraints();
    std::vector<double> xl(static_cast<std::size_t>(n)), xu(xl.size()), gl(static_cast<std::size_t>(m)), gu(gl.size());
    get_bounds_info(n, xl.data(), xu.data(), m, gl.data(), gu.data());
    std::vector<signed char> kinds;
    auto kind = [](double lo, double hi) -> signed char {
      if (lo == hi) return 4;
      return static_cast<signed char>((lo > -1e19 ? 1 : 0) + (hi < 1e19 ? 2 : 0));
    };
    for (std::size_t i = 0; i < xl.size(); ++i) kinds.push_back(kind(xl[i], xu[i]));
    for (std::size_t j = 0; j < gl.size(); ++j) kinds.push_back(kind(gl[j], gu[j]));
    return kinds;
  }

  const Problem* p_ = nullptr;
  Layout l_{0};
  std::vector<double> start_;
  std::map<std::pair<int, int>, int> slots_;
  std::vector<int> slot_of_;  // [n * n]: (row, col) with row >= col -> Hessian slot, -1 none
  std::vector<signed char> bound_kinds_;
  GaussianValues gauss_;  // at the last z Ipopt evaluated (cost())
};

double wrap(double a) { return std::remainder(a, 2 * std::numbers::pi); }

}  // namespace

std::string validate(const Problem& p) {
  auto finite = [](double v) { return std::isfinite(v); };
  if (!(p.dt > 0) || !finite(p.dt)) return "dt must be > 0";
  if (p.steps() < 1) return "reference: at least one step is needed";
  if (static_cast<int>(p.collision.size()) != p.steps() || static_cast<int>(p.heatmap.size()) != p.steps()) {
    return "collision_points and heatmap_points must have one list per reference step (" + std::to_string(p.steps()) + ")";
  }
  const State& s = p.initial;
  if (!finite(s.x) || !finite(s.y) || !finite(s.heading) || !finite(s.speed)) return "state: NaN or infinite value";
  if (s.speed < 0) return "state: speed must be >= 0";
  for (int k = 0; k < p.steps(); ++k) {
    const State& r = p.reference[static_cast<std::size_t>(k)];
    if (!finite(r.x) || !finite(r.y) || !finite(r.heading)) return "reference[" + std::to_string(k) + "]: NaN or infinite value";
    for (int side = 0; side < 2; ++side) {
      const auto& pts = side == 0 ? p.collision[static_cast<std::size_t>(k)] : p.heatmap[static_cast<std::size_t>(k)];
      for (std::size_t i = 0; i < pts.size(); ++i) {
        if (!finite(pts[i].x) || !finite(pts[i].y) || !finite(pts[i].weight)) {
          return std::string(side == 0 ? "collision_points" : "heatmap_points") + "[" + std::to_string(k) + "][" +
                 std::to_string(i) + "]: NaN or infinite value";
        }
      }
    }
  }
  const Bounds& b = p.bounds;
  for (double v : {b.curvature, b.acceleration, b.speed, b.yaw_rate, b.lateral_accel}) {
    if (!(v > 0) || !finite(v)) return "bounds: every bound must be finite and > 0";
  }
  const Weights& w = p.weights;
  for (double v : {w.imitation, w.heading, w.jerk, w.curvature, w.curvature_rate, w.acceleration, w.lateral_accel,
                   w.collision, w.heatmap}) {
    if (!(v >= 0) || !finite(v)) return "weights: every weight must be finite and >= 0";
  }
  if (!(w.sigma_collision > 0) || !(w.sigma_heatmap > 0)) return "weights: sigma must be > 0";
  return {};
}

Trajectory guess_from_reference(const Problem& p) {
  const int steps = p.steps();
  Trajectory t;
  t.states.push_back(p.initial);
  for (int k = 0; k < steps; ++k) {
    const State& prev = t.states.back();
    const State& r = p.reference[static_cast<std::size_t>(k)];
    const double speed = std::clamp(std::hypot(r.x - prev.x, r.y - prev.y) / p.dt, 0.0, speed_bound(p, k + 1));
    // Keep headings continuous with the previous knot (no 2 pi jumps).
    t.states.push_back({r.x, r.y, prev.heading + wrap(r.heading - prev.heading), speed});
  }
  for (int k = 0; k < steps; ++k) {
    const State& a = t.states[static_cast<std::size_t>(k)];
    const State& b = t.states[static_cast<std::size_t>(k + 1)];
    const double kap = a.speed > 0.1 ? (b.heading - a.heading) / (a.speed * p.dt) : 0.0;
    t.controls.emplace_back(std::clamp(kap, -p.bounds.curvature, p.bounds.curvature),
                            std::clamp((b.speed - a.speed) / p.dt, -p.bounds.acceleration, p.bounds.acceleration));
  }
  return t;
}

Trajectory braking_fallback(const Problem& p) {
  Trajectory t;
  t.states.push_back(p.initial);
  for (int k = 0; k < p.steps(); ++k) {
    const State s = t.states.back();
    // Pure pursuit toward the reference point two steps ahead (or the last).
    const State& target = p.reference[static_cast<std::size_t>(std::min(k + 1, p.steps() - 1))];
    const double dx = target.x - s.x, dy = target.y - s.y;
    const double ld2 = dx * dx + dy * dy;
    const double lateral = -std::sin(s.heading) * dx + std::cos(s.heading) * dy;
    double kap = ld2 > 1e-6 ? 2.0 * lateral / ld2 : 0.0;
    double limit = p.bounds.curvature;
    if (s.speed > 1e-9) {
      limit = std::min({limit, p.bounds.yaw_rate / s.speed, p.bounds.lateral_accel / (s.speed * s.speed)});
    }
    kap = std::clamp(kap, -limit, limit);
    // Brake at the limit, never below zero speed.
    const double a = -std::min(p.bounds.acceleration, s.speed / p.dt);
    t.controls.emplace_back(kap, a);
    t.states.push_back({s.x + s.speed * std::cos(s.heading) * p.dt, s.y + s.speed * std::sin(s.heading) * p.dt,
                        s.heading + s.speed * kap * p.dt, s.speed + a * p.dt});
  }
  return t;
}

namespace {
std::vector<double> density(const Problem& p, const Trajectory& t, bool collision) {
  const double sigma = collision ? p.weights.sigma_collision : p.weights.sigma_heatmap;
  std::vector<double> out;
  for (int k = 1; k <= p.steps() && k < static_cast<int>(t.states.size()); ++k) {
    double d = 0.0;
    for (const WeightedPoint& q : (collision ? p.collision : p.heatmap)[static_cast<std::size_t>(k - 1)]) {
      const double ex = t.states[static_cast<std::size_t>(k)].x - q.x, ey = t.states[static_cast<std::size_t>(k)].y - q.y;
      d += q.weight * std::exp(-0.5 * (ex * ex + ey * ey) / (sigma * sigma)) / (2.0 * M_PI * sigma * sigma);
    }
    out.push_back(d);
  }
  return out;
}
}  // namespace

std::vector<double> collision_density(const Problem& p, const Trajectory& t) { return density(p, t, true); }
std::vector<double> heatmap_density(const Problem& p, const Trajectory& t) { return density(p, t, false); }

std::vector<double> nearest_collision_point(const Problem& p, const Trajectory& t) {
  std::vector<double> out;
  for (int k = 1; k <= p.steps() && k < static_cast<int>(t.states.size()); ++k) {
    double d = INFINITY;
    for (const WeightedPoint& q : p.collision[static_cast<std::size_t>(k - 1)])
      d = std::min(d, std::hypot(t.states[static_cast<std::size_t>(k)].x - q.x, t.states[static_cast<std::size_t>(k)].y - q.y));
    out.push_back(d);
  }
  return out;
}

double objective(const Problem& p, const Trajectory& t) {
  const Layout l{p.steps()};
  const std::vector<double> z = pack(l, t);
  return cost(p, l, z.data(), nullptr, nullptr, [](int, int, double) {});
}

std::vector<double> objective_gradient(const Problem& p, const Trajectory& t) {
  const Layout l{p.steps()};
  const std::vector<double> z = pack(l, t);
  std::vector<double> grad(z.size(), 0.0);
  cost(p, l, z.data(), grad.data(), nullptr, [](int, int, double) {});
  return grad;
}

double dynamics_residual(const Problem& p, const Trajectory& t) {
  double worst = 0;
  for (int k = 0; k < p.steps(); ++k) {
    const State& s = t.states[static_cast<std::size_t>(k)];
    const State& n = t.states[static_cast<std::size_t>(k + 1)];
    const auto [kap, a] = t.controls[static_cast<std::size_t>(k)];
    worst = std::max({worst, std::abs(n.x - s.x - s.speed * std::cos(s.heading) * p.dt),
                      std::abs(n.y - s.y - s.speed * std::sin(s.heading) * p.dt),
                      std::abs(n.heading - s.heading - s.speed * kap * p.dt), std::abs(n.speed - s.speed - a * p.dt)});
  }
  const State& s0 = t.states.front();
  worst = std::max({worst, std::abs(s0.x - p.initial.x), std::abs(s0.y - p.initial.y),
                    std::abs(s0.heading - p.initial.heading), std::abs(s0.speed - p.initial.speed)});
  return worst;
}

double bound_violation(const Problem& p, const Trajectory& t) {
  double worst = 0;
  auto over = [&](double v, double limit) { worst = std::max(worst, std::abs(v) - limit); };
  for (int k = 0; k < p.steps(); ++k) {
    const auto [kap, a] = t.controls[static_cast<std::size_t>(k)];
    const double v = t.states[static_cast<std::size_t>(k)].speed;
    over(kap, p.bounds.curvature);
    over(a, p.bounds.acceleration);
    over(v * kap, p.bounds.yaw_rate);
    over(v * v * kap, p.bounds.lateral_accel);
    const double vn = t.states[static_cast<std::size_t>(k + 1)].speed;
    worst = std::max({worst, -vn, vn - speed_bound(p, k + 1)});
  }
  return std::max(worst, 0.0);
}

namespace {

// MUMPS (Debian's sequential build) keeps global state: two calls at once in one process
// corrupt it ("PB allocation in DMUMPS_LOAD_INIT", a double free when two threads end
// their solvers together), so every MUMPS call (initialise, solve, and the teardown in
// the application's destructor) takes this lock.
std::mutex& mumps_mutex() {
  static std::mutex m;
  return m;
}

// A thread's own Ipopt application; it is destroyed when the thread exits, and that
// destruction ends its MUMPS instance, so it too happens under the lock.
struct CachedApplication {
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app;
  bool ready = false;
  Ipopt::SmartPtr<PostSolverNlp> nlp;  // the TNLP `app` solved last
  bool reusable = false;               // ... and it ended so that ReOptimizeTNLP may follow
  bool built_mumps = false;            // `app`'s algorithm objects hold a MUMPS instance
  CachedApplication() = default;
  CachedApplication(const CachedApplication&) = delete;
  CachedApplication& operator=(const CachedApplication&) = delete;
  ~CachedApplication() {
    std::lock_guard lock(mumps_mutex());
    app = nullptr;
    nlp = nullptr;
  }
};

}  // namespace

bool keep_freed_memory() {
  // Heap growth in 64 MiB steps, no trimming below 256 MiB free at the top, and blocks
  // below 32 MiB (glibc's upper bound) from the heap instead of their own mapping.
  bool ok = mallopt(M_TOP_PAD, 64 << 20) == 1;
  ok = mallopt(M_TRIM_THRESHOLD, 256 << 20) == 1 && ok;
  ok = mallopt(M_MMAP_THRESHOLD, 32 << 20) == 1 && ok;
  return ok;
}

Result solve(const Problem& p, const SolverOptions& options, const std::optional<Trajectory>& warm_start) {
  Result result;
  const auto t0 = std::chrono::steady_clock::now();
  if (std::string why = validate(p); !why.empty()) {
    result.status = Status::InvalidInput;
    result.message = why;
    return result;
  }
  const bool warm = warm_start && static_cast<int>(warm_start->states.size()) == p.steps() + 1 &&
                    static_cast<int>(warm_start->controls.size()) == p.steps();
  result.initial_guess = warm ? *warm_start : guess_from_reference(p);
  result.initial_guess.states[0] = p.initial;

  // One application per thread, created and initialised once (that costs more than a
  // solve): per-solve options are set on it before each solve, which reads them. Its TNLP
  // is kept too: a problem of the same structure as the last one (the planner's always
  // are) is solved by ReOptimizeTNLP, on the objects Ipopt built for the last one (its
  // algorithm, spaces, matrices and MUMPS instance) instead of building them again.
  // A journal file or the derivative checker get a fresh application of their own.
  const bool dedicated = options.derivative_check || !options.ipopt_output_file.empty();
  thread_local CachedApplication cached;
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app = dedicated ? IpoptApplicationFactory() : cached.app;
  bool initialised = !dedicated && cached.ready;
  if (!dedicated && Ipopt::IsNull(cached.app)) app = cached.app = IpoptApplicationFactory();
  Ipopt::SmartPtr<PostSolverNlp> nlp = dedicated || Ipopt::IsNull(cached.nlp) ? new PostSolverNlp() : cached.nlp;
  const bool envelope = options.linear_solver == LinearSolver::Envelope;
  // Another linear solver than the kept objects' means building them again.
  const bool same_solver = dedicated || cached.built_mumps == !envelope;
  const bool reoptimize = nlp->load(p, result.initial_guess) && !dedicated && cached.reusable && same_solver;
  // MUMPS is touched when it solves, and when its instance is torn down by a rebuild.
  const bool touches_mumps = !envelope || (!dedicated && cached.built_mumps);
  app->Options()->SetIntegerValue("print_level", 0);
  app->Options()->SetStringValue("sb", "yes");  // no banner
  if (!options.ipopt_output_file.empty()) {
    app->Options()->SetStringValue("output_file", options.ipopt_output_file);
    app->Options()->SetIntegerValue("file_print_level", 5);
  }
  app->Options()->SetNumericValue("tol", options.tolerance);
  // Solutions must satisfy the dynamics to 1e-6 (what "feasible" means in Result).
  app->Options()->SetNumericValue("constr_viol_tol", 1e-8);
  app->Options()->SetIntegerValue("max_iter", options.max_iterations);
  // The time limit is checked per iteration on this thread's CPU clock (intermediate_callback).
  // Ipopt's own max_cpu_time is off (its default, 1e6 s): it counts the process's CPU time
  // from when its objects were built, which ReOptimizeTNLP keeps, so a limit there would
  // stop every solve once the thread had solved for that long.
  app->Options()->SetNumericValue("max_cpu_time", 1e6);
  // Monotone barrier updates: ~20% faster here than the adaptive quality-function
  // oracle, whose extra linear solves cost more than the iterations they save.
  app->Options()->SetStringValue("mu_strategy", "monotone");
  // No scaling of the linear systems: MC19, Ipopt's default with MA27, is HSL's and not
  // shipped; MUMPS runs without it by default too.
  app->Options()->SetStringValue("linear_system_scaling", "none");
  if (envelope) {
    install_envelope_ldl_as_ma27();
    app->Options()->SetStringValue("linear_solver", "ma27");
    // MUMPS' thresholds under Ipopt (mumps_pivtol, mumps_pivtolmax), so that the pivots
    // are as careful as the solver's were; the work arrays at the size asked for.
    app->Options()->SetNumericValue("ma27_pivtol", 1e-6);
    app->Options()->SetNumericValue("ma27_pivtolmax", 0.1);
    app->Options()->SetNumericValue("ma27_la_init_factor", 1.0);
    app->Options()->SetNumericValue("ma27_liw_init_factor", 1.0);
  } else {
    app->Options()->SetStringValue("linear_solver", "mumps");
  }
  if (options.derivative_check) {
    app->Options()->SetStringValue("derivative_test", "second-order");
    app->Options()->SetNumericValue("derivative_test_perturbation", 1e-7);
    app->Options()->SetNumericValue("derivative_test_tol", 1e-4);
  } else if (!dedicated) {
    app->Options()->SetStringValue("derivative_test", "none");
  }
  if (!initialised) {
    std::lock_guard lock(mumps_mutex());
    initialised = app->Initialize() == Ipopt::Solve_Succeeded;
    if (!dedicated) cached.ready = initialised;
  }
  if (!initialised) {
    if (!dedicated) cached.reusable = false;  // the TNLP now holds a problem Ipopt never saw
    result.status = Status::Fallback;
    result.message = "Ipopt failed to initialise; braking fallback";
    result.trajectory = braking_fallback(p);
  } else {
    Ipopt::ApplicationReturnStatus st;
    {
      std::unique_lock lock(mumps_mutex(), std::defer_lock);
      if (touches_mumps) lock.lock();
      nlp->cpu_deadline_ = PostSolverNlp::thread_cpu_seconds() + options.time_limit;
      st = reoptimize ? app->ReOptimizeTNLP(nlp) : app->OptimizeTNLP(nlp);
    }
    if (!dedicated) {
      cached.built_mumps = !envelope;
      // Kept for the next solve after an ordinary end; after an error in Ipopt or in the
      // linear solver, the next solve builds everything again.
      cached.nlp = nlp;
      cached.reusable = st == Ipopt::Solve_Succeeded || st == Ipopt::Solved_To_Acceptable_Level ||
                        st == Ipopt::Maximum_Iterations_Exceeded || st == Ipopt::Maximum_CpuTime_Exceeded ||
                        st == Ipopt::User_Requested_Stop || st == Ipopt::Infeasible_Problem_Detected ||
                        st == Ipopt::Search_Direction_Becomes_Too_Small || st == Ipopt::Restoration_Failed;
    }
    if (st == Ipopt::User_Requested_Stop && nlp->timed_out_) st = Ipopt::Maximum_CpuTime_Exceeded;
    result.iterations = nlp->iterations_;
    const Layout l{p.steps()};
    const bool have = static_cast<int>(nlp->solution_.size()) == l.variables();
    Trajectory candidate = have ? unpack(l, nlp->solution_.data()) : Trajectory{};
    const bool feasible = have && dynamics_residual(p, candidate) <= 1e-6 && bound_violation(p, candidate) <= 1e-6;
    if (st == Ipopt::Solve_Succeeded && feasible) {
      result.status = Status::Solved;
      result.message = "optimal";
    } else if (st == Ipopt::Solved_To_Acceptable_Level && feasible) {
      result.status = Status::Acceptable;
      result.message = "solved to acceptable level";
    } else if (feasible) {
      result.status = Status::BestIterate;
      result.message = std::string("Ipopt stopped (") +
                       (st == Ipopt::Maximum_CpuTime_Exceeded ? "time limit" :
                        st == Ipopt::Maximum_Iterations_Exceeded ? "iteration limit" : "status " + std::to_string(st)) +
                       "); its last iterate is feasible and used";
    } else {
      result.status = Status::Fallback;
      result.message = std::string("Ipopt stopped (") +
                       (st == Ipopt::Maximum_CpuTime_Exceeded ? "time limit" :
                        st == Ipopt::Maximum_Iterations_Exceeded ? "iteration limit" :
                        st == Ipopt::Infeasible_Problem_Detected ? "infeasible" : "status " + std::to_string(st)) +
                       ") without a feasible iterate; braking fallback along the reference";
      candidate = braking_fallback(p);
    }
    result.trajectory = std::move(candidate);
  }
  if (p.initial.speed > p.bounds.speed) {
    result.message += "; initial speed " + std::to_string(p.initial.speed) + " m/s is above the bound " +
                      std::to_string(p.bounds.speed) + " m/s: speeds are bounded by braking at the limit until below";
  }
  if (dedicated) {
    // Its MUMPS instance ends here: under the lock, like every other MUMPS call.
    std::lock_guard lock(mumps_mutex());
    app = nullptr;
  }
  result.objective = objective(p, result.trajectory);
  result.max_dynamics_residual = dynamics_residual(p, result.trajectory);
  result.max_bound_violation = bound_violation(p, result.trajectory);
  result.solve_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

}  // namespace hoplan::solver

// Ipopt 3.11 times each task of every iteration (Ipopt::TimedTask::Start / End): two
// getrusage system calls per read, for CpuTime() and SysTime(), ~950 calls a solve. On
// this project's VM that was ~30 % of a solve (bench/README.md, post-solver). Ipopt 3.14
// can switch the timing off (`timing_statistics no`); 3.11 cannot, but libipopt calls
// both functions through its procedure linkage table, so a program's own definitions of
// them are the ones it reaches (the dynamic linker searches the program first).
//
// What changes: Ipopt's timing statistics (never read by hoplan, only printed into an
// --ipopt-output-file) count wall time as CPU time and no system time, and Ipopt's own
// max_cpu_time would count wall time; hoplan leaves that off (1e6 s) and keeps its own
// limit on the solving thread's CPU time (PostSolverNlp::intermediate_callback above).
namespace hoplan::solver {
namespace {
// Per thread: Ipopt reads the clock ~950 times a solve, and one counter shared by the
// workers' solving threads would bounce its cache line between cores at every read.
thread_local long t_reads = 0;
}  // namespace

long ipopt_clock_reads() { return t_reads; }

}  // namespace hoplan::solver

namespace Ipopt {

// The steady clock is read in user space (vDSO): tens of nanoseconds, not a system call.
Number CpuTime() {
  ++hoplan::solver::t_reads;
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

Number SysTime() { return 0.0; }

}  // namespace Ipopt
