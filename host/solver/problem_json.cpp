#include "host/solver/problem_json.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "host/io/atomic_file.h"

namespace hoplan::solver {
namespace {

[[noreturn]] void bad(const std::string& file, const std::string& field, const std::string& what) {
  throw std::runtime_error(file + ": " + field + ": " + what);
}

double number(const nlohmann::json& j, const std::string& file, const std::string& field) {
  if (!j.is_number()) bad(file, field, "expected a number, got " + std::string(j.type_name()));
  return j.get<double>();
}

void optional_number(const nlohmann::json& obj, const char* key, double& out, const std::string& file,
                     const std::string& prefix) {
  if (obj.contains(key)) out = number(obj.at(key), file, prefix + "." + key);
}

// An object of known keys: a misspelt one ("weigths", "sigma_colision") is an error, not a default.
void only_keys(const nlohmann::json& obj, std::initializer_list<const char*> keys, const std::string& file, const std::string& where) {
  if (!obj.is_object()) bad(file, where, "expected an object");
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    bool known = false;
    for (const char* k : keys) known = known || it.key() == k;
    if (!known) {
      std::string list;
      for (const char* k : keys) list += std::string(list.empty() ? "" : ", ") + k;
      bad(file, where.empty() ? it.key() : where + "." + it.key(), "unknown field (known: " + list + ")");
    }
  }
}

// The largest problem hoplan solves: 16 steps is the planner's; a file may hold more, but
// not so many that setup alone blows through any time limit.
constexpr std::size_t kMaxReferenceSteps = 400;

std::vector<std::vector<WeightedPoint>> points(const nlohmann::json& j, const char* key, int steps,
                                               const std::string& file) {
  std::vector<std::vector<WeightedPoint>> out(static_cast<std::size_t>(steps));
  if (!j.contains(key)) return out;
  const auto& lists = j.at(key);
  if (!lists.is_array() || static_cast<int>(lists.size()) != steps) {
    bad(file, key, "expected an array of " + std::to_string(steps) + " lists (one per reference step)");
  }
  for (int k = 0; k < steps; ++k) {
    const auto& list = lists[static_cast<std::size_t>(k)];
    const std::string at = std::string(key) + "[" + std::to_string(k) + "]";
    if (!list.is_array()) bad(file, at, "expected an array of [x, y, weight]");
    for (std::size_t i = 0; i < list.size(); ++i) {
      const auto& q = list[i];
      const std::string qa = at + "[" + std::to_string(i) + "]";
      if (!q.is_array() || (q.size() != 2 && q.size() != 3)) bad(file, qa, "expected [x, y] or [x, y, weight]");
      out[static_cast<std::size_t>(k)].push_back(
          {number(q[0], file, qa + "[0]"), number(q[1], file, qa + "[1]"), q.size() == 3 ? number(q[2], file, qa + "[2]") : 1.0});
    }
  }
  return out;
}

}  // namespace

ProblemFile parse_problem(const nlohmann::json& j, const std::string& file) {
  ProblemFile pf;
  Problem& p = pf.problem;
  if (!j.is_object()) bad(file, "(top level)", "expected an object");
  only_keys(j, {"dt", "state", "reference", "collision_points", "heatmap_points", "bounds", "weights", "options", "solution", "initial_guess",
                "state_columns", "control_columns", "status", "message", "iterations", "objective", "solve_ms", "max_dynamics_residual",
                "max_bound_violation", "comment"},
            file, "");
  if (j.contains("dt")) p.dt = number(j.at("dt"), file, "dt");
  if (!j.contains("state")) bad(file, "state", "missing");
  const auto& s = j.at("state");
  for (const char* k : {"x", "y", "heading", "speed"}) {
    if (!s.contains(k)) bad(file, std::string("state.") + k, "missing");
  }
  p.initial = {number(s.at("x"), file, "state.x"), number(s.at("y"), file, "state.y"),
               number(s.at("heading"), file, "state.heading"), number(s.at("speed"), file, "state.speed")};
  if (!j.contains("reference") || !j.at("reference").is_array() || j.at("reference").empty()) {
    bad(file, "reference", "expected a non-empty array of [x, y, heading]");
  }
  const auto& ref = j.at("reference");
  if (ref.size() > kMaxReferenceSteps)
    bad(file, "reference", std::to_string(ref.size()) + " steps; at most " + std::to_string(kMaxReferenceSteps));
  for (std::size_t k = 0; k < ref.size(); ++k) {
    const std::string at = "reference[" + std::to_string(k) + "]";
    if (!ref[k].is_array() || ref[k].size() != 3) bad(file, at, "expected [x, y, heading]");
    p.reference.push_back({number(ref[k][0], file, at + "[0]"), number(ref[k][1], file, at + "[1]"),
                           number(ref[k][2], file, at + "[2]"), 0.0});
  }
  p.collision = points(j, "collision_points", p.steps(), file);
  p.heatmap = points(j, "heatmap_points", p.steps(), file);
  if (j.contains("bounds")) {
    const auto& b = j.at("bounds");
    only_keys(b, {"curvature", "acceleration", "speed", "yaw_rate", "lateral_accel"}, file, "bounds");
    optional_number(b, "curvature", p.bounds.curvature, file, "bounds");
    optional_number(b, "acceleration", p.bounds.acceleration, file, "bounds");
    optional_number(b, "speed", p.bounds.speed, file, "bounds");
    optional_number(b, "yaw_rate", p.bounds.yaw_rate, file, "bounds");
    optional_number(b, "lateral_accel", p.bounds.lateral_accel, file, "bounds");
  }
  if (j.contains("weights")) {
    const auto& w = j.at("weights");
    only_keys(w, {"imitation", "heading", "jerk", "curvature", "curvature_rate", "acceleration", "lateral_accel", "collision", "heatmap",
                  "sigma_collision", "sigma_heatmap"},
              file, "weights");
    Weights& x = p.weights;
    optional_number(w, "imitation", x.imitation, file, "weights");
    optional_number(w, "heading", x.heading, file, "weights");
    optional_number(w, "jerk", x.jerk, file, "weights");
    optional_number(w, "curvature", x.curvature, file, "weights");
    optional_number(w, "curvature_rate", x.curvature_rate, file, "weights");
    optional_number(w, "acceleration", x.acceleration, file, "weights");
    optional_number(w, "lateral_accel", x.lateral_accel, file, "weights");
    optional_number(w, "collision", x.collision, file, "weights");
    optional_number(w, "heatmap", x.heatmap, file, "weights");
    optional_number(w, "sigma_collision", x.sigma_collision, file, "weights");
    optional_number(w, "sigma_heatmap", x.sigma_heatmap, file, "weights");
  }
  if (j.contains("options")) {
    const auto& o = j.at("options");
    only_keys(o, {"time_limit", "tolerance", "max_iterations"}, file, "options");
    optional_number(o, "time_limit", pf.options.time_limit, file, "options");
    optional_number(o, "tolerance", pf.options.tolerance, file, "options");
    if (!(pf.options.time_limit > 0.0) || !std::isfinite(pf.options.time_limit)) bad(file, "options.time_limit", "must be a positive number of seconds");
    if (!(pf.options.tolerance > 0.0) || !std::isfinite(pf.options.tolerance)) bad(file, "options.tolerance", "must be positive");
    if (o.contains("max_iterations")) {
      const double m = number(o.at("max_iterations"), file, "options.max_iterations");
      if (!(m >= 1.0 && m <= 100000.0) || m != std::floor(m)) bad(file, "options.max_iterations", "must be a whole number in [1, 100000]");
      pf.options.max_iterations = static_cast<int>(m);
    }
  }
  if (!(p.dt > 0.0) || !std::isfinite(p.dt)) bad(file, "dt", "must be a positive number of seconds");
  return pf;
}

ProblemFile read_problem(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw std::runtime_error(path + ": cannot open");
  nlohmann::json j;
  try {
    f >> j;
  } catch (const nlohmann::json::exception& e) {  // parse errors and out-of-range numbers (1e999)
    throw std::runtime_error(path + ": not valid JSON: " + e.what());
  }
  return parse_problem(j, path);
}

nlohmann::json problem_to_json(const Problem& p, const SolverOptions& o) {
  nlohmann::json j;
  j["dt"] = p.dt;
  j["state"] = {{"x", p.initial.x}, {"y", p.initial.y}, {"heading", p.initial.heading}, {"speed", p.initial.speed}};
  j["reference"] = nlohmann::json::array();
  for (const auto& r : p.reference) j["reference"].push_back({r.x, r.y, r.heading});
  for (const char* key : {"collision_points", "heatmap_points"}) {
    const auto& lists = std::string(key) == "collision_points" ? p.collision : p.heatmap;
    j[key] = nlohmann::json::array();
    for (const auto& list : lists) {
      nlohmann::json l = nlohmann::json::array();
      for (const auto& q : list) l.push_back({q.x, q.y, q.weight});
      j[key].push_back(l);
    }
  }
  const Bounds& b = p.bounds;
  j["bounds"] = {{"curvature", b.curvature}, {"acceleration", b.acceleration}, {"speed", b.speed},
                 {"yaw_rate", b.yaw_rate}, {"lateral_accel", b.lateral_accel}};
  const Weights& w = p.weights;
  j["weights"] = {{"imitation", w.imitation}, {"heading", w.heading}, {"jerk", w.jerk}, {"curvature", w.curvature},
                  {"curvature_rate", w.curvature_rate}, {"acceleration", w.acceleration},
                  {"lateral_accel", w.lateral_accel}, {"collision", w.collision}, {"heatmap", w.heatmap},
                  {"sigma_collision", w.sigma_collision}, {"sigma_heatmap", w.sigma_heatmap}};
  j["options"] = {{"time_limit", o.time_limit}, {"max_iterations", o.max_iterations}, {"tolerance", o.tolerance}};
  return j;
}

nlohmann::json result_to_json(const Result& r) {
  nlohmann::json j;
  j["status"] = to_string(r.status);
  j["message"] = r.message;
  j["iterations"] = r.iterations;
  j["solve_ms"] = r.solve_seconds * 1e3;
  j["objective"] = r.objective;
  j["max_dynamics_residual"] = r.max_dynamics_residual;
  j["max_bound_violation"] = r.max_bound_violation;
  auto traj = [](const Trajectory& t) {
    nlohmann::json s = nlohmann::json::array(), c = nlohmann::json::array();
    for (const auto& x : t.states) s.push_back({x.x, x.y, x.heading, x.speed});
    for (const auto& u : t.controls) c.push_back({u.first, u.second});
    return nlohmann::json{{"states", s}, {"controls", c}};
  };
  j["state_columns"] = {"x", "y", "heading", "speed"};
  j["control_columns"] = {"curvature", "acceleration"};
  j["solution"] = traj(r.trajectory);
  j["initial_guess"] = traj(r.initial_guess);
  return j;
}

void write_json(const std::string& path, const nlohmann::json& j) { io::write_file_atomic(path, j.dump(2) + "\n"); }

}  // namespace hoplan::solver
