#pragma once
// Post-solver problems and results as JSON files (`hoplan solve`).
//
// Problem file:
//   { "dt": 0.5,
//     "state": {"x": 0, "y": 0, "heading": 0, "speed": 8},
//     "reference": [[x, y, heading], ...],                 T entries, ego frame, metres/rad
//     "collision_points": [[[x, y, weight], ...], ...],   optional, T lists
//     "heatmap_points":   [[[x, y, weight], ...], ...],   optional, T lists
//     "bounds":  {"curvature", "acceleration", "speed", "yaw_rate", "lateral_accel"},  optional
//     "weights": {"imitation", "heading", "jerk", "curvature", "curvature_rate",
//                 "acceleration", "lateral_accel", "collision", "heatmap",
//                 "sigma_collision", "sigma_heatmap"},                                  optional
//     "options": {"time_limit", "max_iterations", "tolerance"} }                       optional
#include <nlohmann/json.hpp>
#include <string>

#include "host/solver/post_solver.h"

namespace hoplan::solver {

struct ProblemFile {
  Problem problem;
  SolverOptions options;
};

// Throws std::runtime_error("<file>: <field>: <what>") on any malformed field.
ProblemFile read_problem(const std::string& path);
ProblemFile parse_problem(const nlohmann::json& j, const std::string& name);
nlohmann::json problem_to_json(const Problem& p, const SolverOptions& o);
nlohmann::json result_to_json(const Result& r);
// Writes atomically (temporary name, then rename).
void write_json(const std::string& path, const nlohmann::json& j);

}  // namespace hoplan::solver
