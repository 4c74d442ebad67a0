// hoplan solve: one post-solver problem from a JSON file; the solution as JSON and PNG.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>

#include "host/cli/commands.h"
#include "host/report/solver_picture.h"
#include "host/solver/problem_json.h"

namespace hoplan::cli {
namespace {

struct SolveArgs {
  std::string problem, out, png, linear_solver = "envelope";
  double time_limit = 0.0;  // 0: the file's
};

double sum(const std::vector<double>& v) {
  double s = 0.0;
  for (double x : v) s += x;
  return s;
}

void run_solve(const SolveArgs& a) {
  const solver::ProblemFile pf = solver::read_problem(a.problem);
  const solver::Problem& p = pf.problem;
  std::size_t n_col = 0, n_heat = 0;
  for (const auto& l : p.collision) n_col += l.size();
  for (const auto& l : p.heatmap) n_heat += l.size();
  std::cout << "problem: " << p.steps() << " steps of " << p.dt << " s, " << n_col << " collision points, " << n_heat
            << " heatmap points, start speed " << p.initial.speed << " m/s\n";
  solver::SolverOptions options = pf.options;
  if (a.time_limit > 0.0) options.time_limit = a.time_limit;
  options.linear_solver = a.linear_solver == "mumps" ? solver::LinearSolver::Mumps : solver::LinearSolver::Envelope;
  const solver::Result r = solver::solve(p, options);
  std::cout << "status: " << solver::to_string(r.status) << " (" << r.message << ")\n";
  if (r.status == solver::Status::InvalidInput) throw std::runtime_error(a.problem + ": " + r.message);
  std::cout << "iterations " << r.iterations << ", " << r.solve_seconds * 1e3 << " ms (linear solver " << solver::to_string(options.linear_solver)
            << "), objective " << r.objective
            << " (initial guess " << solver::objective(p, r.initial_guess) << ")\n"
            << "feasibility: max dynamics residual " << r.max_dynamics_residual << ", max bound violation "
            << r.max_bound_violation << "\n";
  {
    // What the solver did to the plan, from the file's points (the map they came from is not in it).
    auto worst = [](const std::vector<double>& v) { return v.empty() ? 0.0 : *std::max_element(v.begin(), v.end()); };
    auto nearest = [](const std::vector<double>& v) { return v.empty() ? INFINITY : *std::min_element(v.begin(), v.end()); };
    std::printf("plan, tau^ -> solution: worst knot's collision density D_o %.3f -> %.3f; nearest collision point %.2f -> %.2f m; "
                "heatmap density D_h, sum over knots %.3f -> %.3f\n",
                worst(solver::collision_density(p, r.initial_guess)), worst(solver::collision_density(p, r.trajectory)),
                nearest(solver::nearest_collision_point(p, r.initial_guess)), nearest(solver::nearest_collision_point(p, r.trajectory)),
                sum(solver::heatmap_density(p, r.initial_guess)), sum(solver::heatmap_density(p, r.trajectory)));
  }
  if (!a.out.empty()) {
    solver::write_json(a.out, solver::result_to_json(r));
    std::cout << "wrote " << a.out << "\n";
  }
  if (!a.png.empty()) {
    report::write_png(a.png, report::solver_picture(p, r));
    std::cout << "wrote " << a.png << " (heatmap points red, collision points yellow, initial grey, final green)\n";
  }
}

}  // namespace

void add_solve(CLI::App& app) {
  auto* cmd = app.add_subcommand("solve", "Run the Ipopt post-solver on a problem file");
  auto args = std::make_shared<SolveArgs>();
  cmd->add_option("--problem", args->problem, "Problem JSON (see host/solver/problem_json.h)")->required();
  cmd->add_option("--out", args->out, "Solution JSON to write");
  cmd->add_option("--png", args->png, "Picture to write");
  cmd->add_option("--linear-solver", args->linear_solver,
                  "Ipopt's linear solver: envelope (hoplan's LDL^T, the default) | mumps (Debian's, for comparison)")
      ->check(CLI::IsMember({"envelope", "mumps"}))
      ->capture_default_str();
  cmd->add_option("--time-limit", args->time_limit,
                  "CPU seconds for the solve, instead of the file's options.time_limit (a planner step's budget)")
      ->check(CLI::Range(0.001, 3600.0));
  cmd->callback([args] { run_solve(*args); });
}

}  // namespace hoplan::cli
