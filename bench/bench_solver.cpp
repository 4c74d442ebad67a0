// Post-solver solve-time distribution over synthetic problems built through the real
// collision-map pipeline (host/solver/synthetic_problems.h): T = 16, S_o = S_h = 40.
//
//   bench_solver [--problems N] [--time-limit S] [--write-examples DIR] [--csv FILE]
//
// Prints the status counts, the solve-time distribution (median, p90, p99, max), Ipopt
// iterations, and the collision-map time per problem (steps 1-5 on the CPU kernels).
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <numeric>
#include <string>
#include <vector>

#include "host/solver/problem_json.h"
#include "host/solver/synthetic_problems.h"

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

}  // namespace

int main(int argc, char** argv) {
  int problems = 200;
  double time_limit = solver::SolverOptions{}.time_limit;
  std::string examples, csv;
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
    else {
      std::fprintf(stderr, "usage: bench_solver [--problems N] [--time-limit S] [--write-examples DIR] [--csv FILE]\n");
      return 2;
    }
  }
  ops::RasterOp raster{ops::ComputeDevice()};
  ops::CollisionOps cops{ops::ComputeDevice()};
  solver::SolverOptions options;
  options.time_limit = time_limit;
  std::vector<double> solve_ms, map_ms, iterations, clearance_gain;
  std::map<std::string, int> statuses;
  int with_collision_points = 0;
  std::ofstream table;
  if (!csv.empty()) {
    table.open(csv);
    table << "seed,description,status,iterations,solve_ms,map_ms,collision_points,heatmap_points,objective_guess,objective\n";
  }
  if (!examples.empty()) std::filesystem::create_directories(examples);
  for (int i = 0; i < problems; ++i) {
    const auto seed = static_cast<std::uint32_t>(i);
    const solver::SyntheticCase c = solver::make_synthetic_case(seed, raster, cops);
    const solver::Result r = solver::solve(c.problem, options);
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
  std::printf("post-solver over %d synthetic problems (T = 16, S_o = S_h = 40, time cap %.0f ms)\n", problems,
              time_limit * 1e3);
  std::printf("status:");
  for (const auto& [k, v] : statuses) std::printf(" %s %d", k.c_str(), v);
  std::printf("\nsolve time ms: median %.2f  p90 %.2f  p99 %.2f  max %.2f  mean %.2f\n", percentile(solve_ms, 0.5),
              percentile(solve_ms, 0.9), percentile(solve_ms, 0.99), percentile(solve_ms, 1.0),
              std::accumulate(solve_ms.begin(), solve_ms.end(), 0.0) / static_cast<double>(solve_ms.size()));
  std::printf("Ipopt iterations: median %.0f  p99 %.0f  max %.0f\n", percentile(iterations, 0.5),
              percentile(iterations, 0.99), percentile(iterations, 1.0));
  std::printf("collision map (steps 1-5, CPU kernels) ms: median %.2f  p99 %.2f\n", percentile(map_ms, 0.5),
              percentile(map_ms, 0.99));
  std::printf("problems with collision points: %d; min clearance to them, solution minus tau^: median %+.2f m\n",
              with_collision_points, percentile(clearance_gain, 0.5));
  return 0;
}
