#pragma once
// The Ipopt post-solver (host/solver/problem.h has the formulation). Exact gradients
// and Hessian of the Lagrangian; warm start from tau^ or a previous solution; a CPU
// time cap; and a result that always says what happened and is always dynamically
// feasible: Ipopt's solution, else its last iterate if feasible, else a braking
// fallback along tau^.
#include <optional>

#include "host/solver/problem.h"

namespace hoplan::solver {

// Validates the problem (NaN, sizes, sigma > 0, bounds > 0); an empty string when fine.
std::string validate(const Problem& p);

// The initial guess from tau^ (speeds and controls by differences, clamped to bounds).
Trajectory guess_from_reference(const Problem& p);

// A feasible trajectory that follows tau^'s path while braking as hard as allowed:
// pure pursuit with curvature clamped to every bound, integrated with the dynamics.
Trajectory braking_fallback(const Problem& p);

// Once per process, before the first solve: glibc's allocator keeps the memory a solve
// frees instead of returning it to the kernel. Ipopt and MUMPS allocate and free their
// work arrays at every iteration; with glibc's defaults the heap's top is trimmed and
// re-grown each time, and the page faults cost a quarter of a solve (bench/README.md).
// Returns false when glibc refused a setting. Memory use: the process keeps up to
// 256 MiB per allocator arena that it freed (a planner holds far less).
bool keep_freed_memory();

// How many times Ipopt has read its task clock on this thread through hoplan's
// replacement (the end of post_solver.cpp says why Ipopt 3.11's clock is replaced). It
// grows with every solve where the replacement is in effect; 0 means libipopt still calls
// its own, a getrusage system call per read.
long ipopt_clock_reads();

// Solves. `warm_start` (e.g. the previous step's solution, re-expressed in this step's
// frame) replaces the guess from tau^ when given and of the right size.
Result solve(const Problem& p, const SolverOptions& options = {},
             const std::optional<Trajectory>& warm_start = std::nullopt);

// The cost of a trajectory under the problem (the objective Ipopt minimises), and its
// exact gradient in the solver's variable order: states (x, y, psi, v) of knots 0..T,
// then controls (kappa, a) of steps 0..T-1.
double objective(const Problem& p, const Trajectory& t);

// D_o (collision) or D_h (heatmap) of eq. 4-5 at each knot 1..T: the step's points'
// normalised Gaussians summed at the knot (the map smoothed, where the points came from one).
std::vector<double> collision_density(const Problem& p, const Trajectory& t);
std::vector<double> heatmap_density(const Problem& p, const Trajectory& t);
// The distance from each knot 1..T to its step's nearest collision point (inf if none).
std::vector<double> nearest_collision_point(const Problem& p, const Trajectory& t);
std::vector<double> objective_gradient(const Problem& p, const Trajectory& t);

}  // namespace hoplan::solver
