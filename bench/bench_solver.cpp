// Post-solver solve-time distribution over synthetic problems built through the real
// collision-map pipeline (host/solver/synthetic_problems.h): T = 16, S_o = S_h = 40.
//
//   bench_solver [--problem-dir DIR [--repeats R]] [--allocator keep|default] [--linear-solver envelope|mumps] [--problems N] [--time-limit S] [--write-examples DIR] [--csv FILE]
//                [--first-seed K] [--collision L] [--sigma-o M] [--points-o S] [--heatmap L] [--sigma-h M] [--points-h S]
//
// --problem-dir solves problem files instead (hoplan solve's format; closed-loop ones come
// from `hoplan simulate --planner-option dump_problems=K`), each R times.
//
// Prints the status counts, the solve-time distribution (median, p90, p99, max), Ipopt
// iterations, the collision-map time per problem (steps 1-5 on the CPU kernels), and what
// the solver does to the plan: of the problems whose tau^ has a knot in collision (the
// collision map O^ >= theta_o at the knot), how many come out clear, and the collision
// density and non-drivable clearance along the plan, tau^ -> solution.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <numeric>
#include <string>
#include <vector>

#include "host/planners/hoplan_planner.h"
#include "host/solver/problem_json.h"
#include "host/eval/synthetic_problems.h"

using namespace hoplan;

namespace {

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const std::size_t i = static_cast<std::size_t>(pos);
  const double f = pos - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

double min_clearance(const solver::Problem& p, const solver::Trajectory& t) {
  double d = 1e9;
  for (int k = 1; k <= p.steps(); ++k)
    for (const auto& q : p.collision[static_cast<std::size_t>(k - 1)])
      d = std::min(d, std::hypot(t.states[static_cast<std::size_t>(k)].x - q.x, t.states[static_cast<std::size_t>(k)].y - q.y));
  return d;
}

// The largest of sign * v over the knots on the map (NaN: off the map).
template <typename T>
double worst(const std::vector<T>& v, double sign) {
  double w = -1e300;
  for (T x : v)
    if (std::isfinite(x)) w = std::max(w, sign * static_cast<double>(x));
  return w;
}

// The status counts and the solve-time distribution, as both modes print them.
void print_solves(const std::map<std::string, int>& statuses, const std::vector<double>& solve_ms) {
  std::printf("status:");
  for (const auto& [k, v] : statuses) std::printf(" %s %d", k.c_str(), v);
  std::printf("\nsolve time ms: median %.2f  p90 %.2f  p99 %.2f  max %.2f  mean %.2f\n", percentile(solve_ms, 0.5),
              percentile(solve_ms, 0.9), percentile(solve_ms, 0.99), percentile(solve_ms, 1.0),
              std::accumulate(solve_ms.begin(), solve_ms.end(), 0.0) / static_cast<double>(solve_ms.size()));
}

// Problem files under `dir` (hoplan solve's format, e.g. a run's pictures/ folder written
// with step_problems=1), each solved
// `repeats` times with the file's own options; the solve-time and iteration distribution.
int solve_files(const std::string& dir, int repeats, const std::string& csv, solver::LinearSolver linear_solver) {
  std::vector<std::filesystem::path> paths;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
    if (e.path().extension() == ".json") paths.push_back(e.path());
  std::sort(paths.begin(), paths.end());
  if (paths.empty()) {
    std::fprintf(stderr, "bench_solver: %s: no .json problem files\n", dir.c_str());
    return 2;
  }
  std::vector<solver::ProblemFile> files;
  for (const auto& p : paths) {
    files.push_back(solver::read_problem(p.string()));
    files.back().options.linear_solver = linear_solver;
  }
  std::vector<double> solve_ms, iterations;
  std::map<std::string, int> statuses;
  double objective_sum = 0.0;
  std::ofstream table;
  if (!csv.empty()) {
    table.open(csv);
    table << "file,round,status,iterations,solve_ms,objective\n";
    table.precision(17);
  }
  for (int r = 0; r < repeats; ++r)
    for (std::size_t i = 0; i < files.size(); ++i) {
      const solver::Result res = solver::solve(files[i].problem, files[i].options);
      solve_ms.push_back(res.solve_seconds * 1e3);
      iterations.push_back(res.iterations);
      statuses[solver::to_string(res.status)]++;
      if (r == 0) objective_sum += res.objective;
      if (table)
        table << paths[i].filename().string() << "," << r << "," << solver::to_string(res.status) << "," << res.iterations << ","
              << res.solve_seconds * 1e3 << "," << res.objective << "\n";
    }
  std::printf("post-solver over %zu problem files from %s, %d round(s), linear solver %s\n", files.size(), dir.c_str(), repeats,
              solver::to_string(linear_solver));
  print_solves(statuses, solve_ms);
  std::printf("Ipopt iterations: median %.0f  p90 %.0f  p99 %.0f  max %.0f\n", percentile(iterations, 0.5), percentile(iterations, 0.9),
              percentile(iterations, 0.99), percentile(iterations, 1.0));
  std::printf("objective, sum over the files: %.6g\n", objective_sum);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  int problems = 200;
  double time_limit = solver::SolverOptions{}.time_limit;
  std::string examples, csv;
  solver::Weights weights;
  std::string problem_dir;
  int repeats = 1;
  bool keep_freed = true;  // as `hoplan` runs (solver::keep_freed_memory); --allocator default for glibc's own
  solver::LinearSolver linear_solver = solver::SolverOptions{}.linear_solver;
  int first_seed = 0;  // problems are seeds first_seed .. first_seed + N - 1 (tune on some, judge on others)
  collision::CollisionMapConfig config;
  config.grid = planners::kCollisionGrid;  // the planner's: 120 m ahead
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "bench_solver: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--problems") problems = std::stoi(next());
    else if (a == "--time-limit") time_limit = std::stod(next());
    else if (a == "--write-examples") examples = next();
    else if (a == "--csv") csv = next();
    else if (a == "--problem-dir") problem_dir = next();
    else if (a == "--repeats") repeats = std::stoi(next());
    else if (a == "--allocator") {
      const std::string v = next();
      if (v != "keep" && v != "default") {
        std::fprintf(stderr, "bench_solver: --allocator: keep or default, not %s\n", v.c_str());
        return 2;
      }
      keep_freed = v == "keep";
    }
    else if (a == "--linear-solver") {
      const std::string v = next();
      if (v != "envelope" && v != "mumps") {
        std::fprintf(stderr, "bench_solver: --linear-solver: envelope or mumps, not %s\n", v.c_str());
        return 2;
      }
      linear_solver = v == "envelope" ? solver::LinearSolver::Envelope : solver::LinearSolver::Mumps;
    }
    else if (a == "--first-seed") first_seed = std::stoi(next());
    else if (a == "--collision") weights.collision = std::stod(next());
    else if (a == "--sigma-o") weights.sigma_collision = std::stod(next());
    else if (a == "--heatmap") weights.heatmap = std::stod(next());
    else if (a == "--sigma-h") weights.sigma_heatmap = std::stod(next());
    else if (a == "--imitation") weights.imitation = std::stod(next());
    else if (a == "--points-o") config.collision_points = std::stoi(next());
    else if (a == "--points-h") config.heatmap_points = std::stoi(next());
    else {
      std::fprintf(stderr,
                   "usage: bench_solver [--problem-dir DIR [--repeats R]] [--allocator keep|default] [--linear-solver envelope|mumps] [--problems N] [--time-limit S] [--write-examples DIR] [--csv FILE] [--first-seed K] [--collision L] [--sigma-o M]"
                   " [--points-o S] [--heatmap L] [--sigma-h M] [--points-h S] [--imitation L]\n");
      return 2;
    }
  }
  if (keep_freed && !solver::keep_freed_memory()) std::fprintf(stderr, "bench_solver: glibc refused an allocator setting\n");
  if (!problem_dir.empty()) {
    try {
      return solve_files(problem_dir, repeats, csv, linear_solver);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "bench_solver: %s\n", e.what());
      return 2;
    }
  }
  ops::RasterOp raster{ops::ComputeDevice()};
  ops::CollisionOps cops{ops::ComputeDevice()};
  solver::SolverOptions options;
  options.time_limit = time_limit;
  options.linear_solver = linear_solver;
  std::vector<double> solve_ms, map_ms, iterations, clearance_gain, density_gain, clearance_before, clearance_after;
  int in_collision = 0, came_clear = 0, made_collide = 0;
  std::map<std::string, int> statuses;
  int with_collision_points = 0;
  std::ofstream table;
  if (!csv.empty()) {
    table.open(csv);
    table << "seed,description,status,iterations,solve_ms,map_ms,collision_points,heatmap_points,objective_guess,objective\n";
  }
  if (!examples.empty()) std::filesystem::create_directories(examples);
  for (int i = 0; i < problems; ++i) {
    const auto seed = static_cast<std::uint32_t>(first_seed + i);
    eval::SyntheticCase c = eval::make_synthetic_case(seed, raster, cops, config);
    c.problem.weights = weights;
    const solver::Result r = solver::solve(c.problem, options);
    // What the solver did to the plan: collision density and clearance, tau^ -> solution.
    const auto density_before = collision::collision_density(c.map, config.grid, r.initial_guess.states);
    const auto density_after = collision::collision_density(c.map, config.grid, r.trajectory.states);
    const auto clear_before = collision::non_drivable_clearance(c.map, config.grid, r.initial_guess.states);
    const auto clear_after = collision::non_drivable_clearance(c.map, config.grid, r.trajectory.states);
    const double worst_before = worst(density_before, 1.0), worst_after = worst(density_after, 1.0);
    if (worst_before >= config.collision_threshold) {
      ++in_collision;
      if (worst_after < config.collision_threshold) ++came_clear;
      density_gain.push_back(worst_after - worst_before);
      clearance_before.push_back(-worst(clear_before, -1.0));
      clearance_after.push_back(-worst(clear_after, -1.0));
    } else if (worst_after >= config.collision_threshold) {
      ++made_collide;
    }
    statuses[solver::to_string(r.status)]++;
    solve_ms.push_back(r.solve_seconds * 1e3);
    map_ms.push_back(c.map_seconds * 1e3);
    iterations.push_back(r.iterations);
    std::size_t n_col = 0, n_heat = 0;
    for (const auto& l : c.problem.collision) n_col += l.size();
    for (const auto& l : c.problem.heatmap) n_heat += l.size();
    if (n_col) {
      ++with_collision_points;
      clearance_gain.push_back(min_clearance(c.problem, r.trajectory) - min_clearance(c.problem, r.initial_guess));
    }
    if (table) {
      table << seed << ",\"" << c.description << "\"," << solver::to_string(r.status) << "," << r.iterations << ","
            << r.solve_seconds * 1e3 << "," << c.map_seconds * 1e3 << "," << n_col << "," << n_heat << ","
            << solver::objective(c.problem, r.initial_guess) << "," << r.objective << "\n";
    }
    if (!examples.empty() && i < 4) {
      const std::string path = examples + "/synthetic_" + std::to_string(i) + ".json";
      solver::write_json(path, solver::problem_to_json(c.problem, options));
      std::printf("wrote %s (%s)\n", path.c_str(), c.description.c_str());
    }
    if ((i + 1) % 50 == 0) std::fprintf(stderr, "  %d / %d problems\n", i + 1, problems);
  }
  std::printf("post-solver over %d synthetic problems (T = 16, S_o = %d, S_h = %d, time cap %.0f ms, linear solver %s)\n", problems,
              config.collision_points, config.heatmap_points, time_limit * 1e3, solver::to_string(linear_solver));
  std::printf("weights: imitation %.3g, collision %.3g (sigma %.2f m), heatmap %.3g (sigma %.2f m)\n", weights.imitation, weights.collision,
              weights.sigma_collision, weights.heatmap, weights.sigma_heatmap);
  print_solves(statuses, solve_ms);
  std::printf("Ipopt iterations: median %.0f  p99 %.0f  max %.0f\n", percentile(iterations, 0.5),
              percentile(iterations, 0.99), percentile(iterations, 1.0));
  std::printf("collision map (steps 1-5, CPU kernels) ms: median %.2f  p99 %.2f\n", percentile(map_ms, 0.5),
              percentile(map_ms, 0.99));
  std::printf("problems with collision points: %d; min clearance to them, solution minus tau^: median %+.2f m\n",
              with_collision_points, percentile(clearance_gain, 0.5));
  std::printf("tau^ in collision (a knot with O^ >= %.2f): %d problems; the solution clear in %d (%.0f %%); clear tau^ made to collide: %d\n",
              config.collision_threshold, in_collision, came_clear, in_collision ? 100.0 * came_clear / in_collision : 0.0, made_collide);
  std::printf("  worst knot's collision density, solution minus tau^: median %+.2f; min clearance to non-drivable cells: median %.2f -> %.2f m\n",
              percentile(density_gain, 0.5), percentile(clearance_before, 0.5), percentile(clearance_after, 0.5));
  return 0;
}
