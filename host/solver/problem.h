#pragma once
// The post-solver's problem (the paper's eq. 3-5), in the ego frame at t0.
//
//   states  s_k = (x, y, psi, v), k = 0..T      (rear axle, metres, radians, m/s)
//   controls u_k = (kappa, a),    k = 0..T-1    (curvature 1/m, acceleration m/s^2)
//   dynamics  x' = x + v cos(psi) dt,  y' = y + v sin(psi) dt,  psi' = psi + v kappa dt,
//             v' = v + a dt           (equality constraints; s_0 fixed to the ego state)
//   bounds    |kappa| <= kappa_max, |a| <= accel_max, 0 <= v <= speed_max,
//             |v kappa| <= yaw_rate_max, |v^2 kappa| <= lateral_accel_max
//   cost      imitation * sum_k (|p_k - p^_k|^2 + heading_weight * (psi_k - psi^_k)^2)
//           + jerk * sum ((a_{k+1} - a_k) / dt)^2 + curvature * sum kappa^2
//           + curvature_rate * sum ((kappa_{k+1} - kappa_k) / dt)^2 + acceleration * sum a^2
//           + lateral_accel * sum (v^2 kappa)^2
//           + collision * sum_k D_o(p_k) - heatmap * sum_k D_h(p_k)
//   D(p) = sum_i w_i N(p; q_i, sigma) over step k's points, N the normalised Gaussian
//   exp(-|p - q|^2 / (2 sigma^2)) / (2 pi sigma^2) (eq. 4-5). A point from a map carries
//   w = the map's value x the pixel's area (collision::to_solver_points), so D is that map
//   smoothed by the Gaussian over the selected pixels: the same numbers at any S or
//   resolution, up to the area the selection covers.
#include <string>
#include <vector>

namespace hoplan::solver {

struct State {
  double x = 0, y = 0, heading = 0, speed = 0;
};

struct WeightedPoint {
  double x = 0, y = 0, weight = 1;
};

struct Bounds {
  double curvature = 0.25;      // 1/m
  double acceleration = 5.0;    // m/s^2
  double speed = 30.0;          // m/s (the speed limit)
  double yaw_rate = 2.5;        // rad/s
  double lateral_accel = 5.0;   // m/s^2
};

// Defaults: docs/conventions.md's starting points for imitation and the comfort regularisers;
// the collision and heatmap terms chosen with bench_solver on tuning seeds
// (docs/post-solver.md). D is the map smoothed by a normalised Gaussian: sigma_o = 0.5 m
// (one pixel) lets a knot feel a collision region from about a metre out, and
// lambda_o = 20 makes a knot deep in a region (D ~ 1) cost what moving it 14 m off tau^
// would (lambda_imi d^2 = 0.1 d^2), so it leaves; a wider sigma_o (0.7 m) clears a few
// more cases but pushes a free plan ~0.7 m off its lane centre from the road's edge.
// The heatmap pulls with lambda_h = 3 over sigma_h = 0.5 m (two heatmap pixels): tuned
// in closed loop on a tuning suite (CLS-NR 0.35 at 0, 0.40 at 1, 0.50 at 3, 0.43-0.47 at 6-12).
struct Weights {
  double imitation = 0.1;
  double heading = 1.0;          // relative weight of heading error in the imitation term
  double jerk = 1e-3;
  double curvature = 1e-2;
  double curvature_rate = 1e-2;
  double acceleration = 1e-3;
  double lateral_accel = 1e-3;
  double collision = 20.0;
  double heatmap = 3.0;
  double sigma_collision = 0.5;  // m
  double sigma_heatmap = 0.5;    // m
};

// The linear solver under Ipopt's Newton steps: hoplan's envelope LDL^T (envelope_ldl.h,
// through Ipopt's MA27 slot) or Debian's MUMPS (serialised process-wide: it keeps global state).
enum class LinearSolver { Envelope, Mumps };
const char* to_string(LinearSolver s);

struct SolverOptions {
  double time_limit = 0.05;  // seconds of the solving thread's CPU time (checked every Ipopt iteration)
  int max_iterations = 100;
  double tolerance = 1e-6;
  bool derivative_check = false;  // Ipopt's second-order derivative test (slow; for tests)
  std::string ipopt_output_file;  // Ipopt's journal (with print level 5) when set
  LinearSolver linear_solver = LinearSolver::Envelope;
};

struct Problem {
  double dt = 0.5;
  State initial;
  std::vector<State> reference;                           // tau^_1..T: x, y, heading (speed unused)
  std::vector<std::vector<WeightedPoint>> collision;      // [T] points per step (may be empty)
  std::vector<std::vector<WeightedPoint>> heatmap;        // [T]
  Bounds bounds;
  Weights weights;
  int steps() const { return static_cast<int>(reference.size()); }
};

struct Trajectory {
  std::vector<State> states;                  // T + 1, states[0] = initial
  std::vector<std::pair<double, double>> controls;  // T: (curvature, acceleration)
};

enum class Status { Solved, Acceptable, BestIterate, Fallback, InvalidInput };
const char* to_string(Status s);

struct Result {
  Status status = Status::InvalidInput;
  std::string message;        // what happened, in words (Ipopt's status, the fallback's reason)
  Trajectory trajectory;      // always dynamically feasible unless status is InvalidInput
  Trajectory initial_guess;
  int iterations = 0;
  double solve_seconds = 0;
  double objective = 0;
  double max_dynamics_residual = 0;
  double max_bound_violation = 0;
};

// Checks a trajectory against the problem's dynamics and bounds.
double dynamics_residual(const Problem& p, const Trajectory& t);
double bound_violation(const Problem& p, const Trajectory& t);

}  // namespace hoplan::solver
