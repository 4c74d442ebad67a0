#include "host/solver/problem_json.h"
#include "host/io/atomic_file.h"

#include <filesystem>
#include <fstream>
#include <stdexcept>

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
    optional_number(b, "curvature", p.bounds.curvature, file, "bounds");
    optional_number(b, "acceleration", p.bounds.acceleration, file, "bounds");
    optional_number(b, "speed", p.bounds.speed, file, "bounds");
    optional_number(b, "yaw_rate", p.bounds.yaw_rate, file, "bounds");
    optional_number(b, "lateral_accel", p.bounds.lateral_accel, file, "bounds");
  }
  if (j.contains("weights")) {
    const auto& w = j.at("weights");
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
    optional_number(o, "time_limit", pf.options.time_limit, file, "options");
    optional_number(o, "tolerance", pf.options.tolerance, file, "options");
    if (o.contains("max_iterations")) pf.options.max_iterations = static_cast<int>(number(o.at("max_iterations"), file, "options.max_iterations"));
  }
  return pf;
}

ProblemFile read_problem(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw std::runtime_error(path + ": cannot open");
  nlohmann::json j;
  try {
    f >> j;
  } catch (const nlohmann::json::parse_error& e) {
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
