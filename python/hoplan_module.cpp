// hoplan's Python module (`hoplan._hoplan`, re-exported by python/hoplan/__init__.py):
// the stages of the paper's planner as functions on numpy arrays, the nuPlan reader and
// the simulator, and a planner stepped from Python (what hoplan.nuplan's devkit planners
// call). Every stage runs on the CPU kernels. Arrays come in as float32 C-contiguous
// (converted if they are not: one copy into hoplan's tensors) and go out without a copy:
// the result's buffer is handed to numpy. hoplan's errors arrive as Python exceptions
// with hoplan's message: std::invalid_argument as ValueError, the rest as RuntimeError.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "host/planners/registry.h"
#include "host/collision/collision_map.h"
#include "host/features/raster_features.h"
#include "host/metrics/metrics.h"
#include "host/nn/network.h"
#include "host/nuplan/map_io.h"
#include "host/nuplan/scenarios.h"
#include "host/sim/planner.h"
#include "host/sim/simulation.h"
#include "host/solver/post_solver.h"

namespace py = pybind11;
using namespace hoplan;

namespace {

using FloatIn = py::array_t<float, py::array::c_style | py::array::forcecast>;
using DoubleIn = py::array_t<double, py::array::c_style | py::array::forcecast>;

// A float buffer handed to numpy as is (the capsule owns it).
py::array_t<float> to_numpy(std::vector<float>&& data, std::vector<py::ssize_t> shape) {
  auto* owned = new std::vector<float>(std::move(data));
  py::capsule free_it(owned, [](void* p) { delete static_cast<std::vector<float>*>(p); });
  return py::array_t<float>(shape, owned->data(), free_it);
}
py::array_t<double> to_numpy(std::vector<double>&& data, std::vector<py::ssize_t> shape) {
  auto* owned = new std::vector<double>(std::move(data));
  py::capsule free_it(owned, [](void* p) { delete static_cast<std::vector<double>*>(p); });
  return py::array_t<double>(shape, owned->data(), free_it);
}

// An array of rank 2..4 as an NCHW tensor (leading dimensions of 1 added).
Tensor to_tensor(const FloatIn& a, const char* what) {
  if (a.ndim() < 2 || a.ndim() > 4)
    throw std::invalid_argument(std::string(what) + ": expected an array of 2 to 4 dimensions, got " + std::to_string(a.ndim()));
  Shape s{1, 1, 1, 1};
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s[static_cast<size_t>(4 - a.ndim() + i)] = static_cast<int>(a.shape(i));
  Tensor t(s);
  std::copy(a.data(), a.data() + a.size(), t.data());
  for (float v : t.storage())
    if (!std::isfinite(v)) throw std::invalid_argument(std::string(what) + ": holds NaN or Inf");
  return t;
}

std::vector<solver::State> to_states(const DoubleIn& a, const char* what, int columns) {
  if (a.ndim() != 2 || a.shape(1) != columns)
    throw std::invalid_argument(std::string(what) + ": expected shape (N, " + std::to_string(columns) + ")");
  std::vector<solver::State> out;
  for (py::ssize_t i = 0; i < a.shape(0); ++i) {
    const double* r = a.data(i, 0);
    out.push_back({r[0], r[1], r[2], columns > 3 ? r[3] : 0.0});
  }
  return out;
}

py::array_t<double> states_to_numpy(const std::vector<solver::State>& s) {
  std::vector<double> d;
  for (const auto& x : s) d.insert(d.end(), {x.x, x.y, x.heading, x.speed});
  return to_numpy(std::move(d), {static_cast<py::ssize_t>(s.size()), 4});
}

std::vector<py::array_t<double>> points_to_numpy(const std::vector<std::vector<solver::WeightedPoint>>& pts) {
  std::vector<py::array_t<double>> out;
  for (const auto& step : pts) {
    std::vector<double> d;
    for (const auto& p : step) d.insert(d.end(), {p.x, p.y, p.weight});
    out.push_back(to_numpy(std::move(d), {static_cast<py::ssize_t>(step.size()), 3}));
  }
  return out;
}

std::vector<std::vector<solver::WeightedPoint>> points_from(const std::vector<DoubleIn>& steps, const char* what) {
  std::vector<std::vector<solver::WeightedPoint>> out;
  for (const auto& a : steps) {
    if (a.size() == 0) {
      out.emplace_back();
      continue;
    }
    if (a.ndim() != 2 || a.shape(1) != 3) throw std::invalid_argument(std::string(what) + ": each step is an (N, 3) array of x, y, weight");
    std::vector<solver::WeightedPoint> s;
    for (py::ssize_t i = 0; i < a.shape(0); ++i) s.push_back({*a.data(i, 0), *a.data(i, 1), *a.data(i, 2)});
    out.push_back(std::move(s));
  }
  return out;
}

// ---- the nuPlan reader
struct Dataset {
  nuplan::Dataset d;
  std::vector<nuplan::ScenarioRef> refs;
  std::map<std::string, std::shared_ptr<scene::Map>> maps;

  explicit Dataset(const std::string& root) : d(nuplan::open_dataset(root)) {
    refs = nuplan::find_scenarios(d, nuplan::ScenarioFilter::challenge());
  }
  const nuplan::ScenarioRef& ref(const std::string& token) const {
    for (const auto& r : refs)
      if (r.token == token) return r;
    throw std::invalid_argument(d.root + ": no challenge scenario with token '" + token + "'");
  }
  scene::Scenario scenario(const std::string& token) const {
    const auto& r = ref(token);
    return nuplan::load_scenario(nuplan::LogReader(r.db_path), r);
  }
  std::shared_ptr<scene::Map> map(const std::string& name) {
    auto& m = maps[name];
    if (!m) m = std::make_shared<scene::Map>(nuplan::read_map(d.maps_root, name));
    return m;
  }
};

// A frame as Planner.compute takes it: the ego row, the objects' dicts, the lights' pairs.
py::dict frame_dict(const scene::Frame& f) {
  py::dict d;
  const scene::EgoState& e = f.ego;
  d["ego"] = std::vector<double>{static_cast<double>(f.timestamp_us), e.rear_axle.x, e.rear_axle.y, e.rear_axle.heading, e.vx, e.vy, e.ax, e.ay,
                                 e.yaw_rate};
  py::list objects;
  for (const auto& o : f.objects) {
    py::dict x;
    x["token"] = o.track_token, x["type"] = std::string(scene::category_name(o.type));
    x["x"] = o.center.x, x["y"] = o.center.y, x["heading"] = o.center.heading;
    x["length"] = o.length, x["width"] = o.width, x["vx"] = o.vx, x["vy"] = o.vy;
    objects.append(x);
  }
  d["objects"] = objects;
  py::list lights;
  for (const auto& l : f.lights) lights.append(py::make_tuple(l.lane_connector_id, std::string(scene::light_status_name(l.status))));
  d["lights"] = lights;
  return d;
}

py::dict scenario_dict(const Dataset& ds, const std::string& token) {
  const scene::Scenario s = ds.scenario(token);
  py::dict d;
  d["token"] = s.token, d["type"] = s.type, d["log"] = s.log_name, d["map"] = s.map_location;
  d["route_roadblock_ids"] = s.route_roadblock_ids;
  if (s.mission_goal) d["mission_goal"] = std::vector<double>{s.mission_goal->x, s.mission_goal->y, s.mission_goal->heading};
  else d["mission_goal"] = py::none();
  py::list history, frames;
  for (const auto& f : s.history) history.append(frame_dict(f));
  for (const auto& f : s.frames) frames.append(frame_dict(f));
  d["history"] = history;
  d["frames"] = frames;
  return d;
}

py::array_t<float> features_of(Dataset& ds, const std::string& token, int iteration) {
  const scene::Scenario s = ds.scenario(token);
  if (iteration < 0 || iteration >= static_cast<int>(s.frames.size()))
    throw std::invalid_argument("iteration " + std::to_string(iteration) + " is not in [0, " + std::to_string(s.frames.size()) + ")");
  features::FeatureBuilder builder{ops::ComputeDevice()};
  Tensor x;
  builder.build(*ds.map(s.map_location), features::feature_input(s, iteration), x);
  const Shape sh = x.shape();
  return to_numpy(std::move(x.storage()), {sh[1], sh[2], sh[3]});
}

// ---- the raster kernel from primitives (metres, in the grid's frame)
py::array_t<float> rasterize(const std::vector<py::dict>& polygons, const std::vector<py::dict>& polylines, const std::vector<py::dict>& boxes,
                             int channels, int rows, int cols, double resolution, const std::string& coverage) {
  if (channels < 1) throw std::invalid_argument("channels: at least 1");
  kernels::RasterScene scene;
  auto points = [](const py::dict& d, const char* what) {
    const DoubleIn a = d["points"].cast<DoubleIn>();
    if (a.ndim() != 2 || a.shape(1) != 2) throw std::invalid_argument(std::string(what) + ": points is an (N, 2) array of x, y metres");
    std::vector<kernels::Vec2> out;
    for (py::ssize_t i = 0; i < a.shape(0); ++i) out.push_back({*a.data(i, 0), *a.data(i, 1)});
    return out;
  };
  auto channel_of = [&](const py::dict& d, const char* what) {
    const int c = d.contains("channel") ? d["channel"].cast<int>() : 0;
    if (c < 0 || c >= channels)
      throw std::invalid_argument(std::string(what) + ": channel " + std::to_string(c) + " is not in [0, " + std::to_string(channels) + ")");
    return c;
  };
  auto value_of = [](const py::dict& d) { return d.contains("value") ? d["value"].cast<float>() : 1.0f; };
  for (const auto& d : polygons) scene.polygons.push_back({points(d, "polygon"), channel_of(d, "polygon"), value_of(d)});
  for (const auto& d : polylines)
    scene.polylines.push_back({points(d, "polyline"), d.contains("width") ? d["width"].cast<double>() : 0.5, channel_of(d, "polyline"), value_of(d)});
  for (const auto& d : boxes)
    scene.boxes.push_back({{d["x"].cast<double>(), d["y"].cast<double>()}, d.contains("heading") ? d["heading"].cast<double>() : 0.0,
                           d["length"].cast<double>(), d["width"].cast<double>(), channel_of(d, "box"), value_of(d)});
  kernels::Coverage cov;
  if (coverage == "hard") cov = kernels::Coverage::Hard;
  else if (coverage == "aa2") cov = kernels::Coverage::AntiAlias2;
  else if (coverage == "aa4") cov = kernels::Coverage::AntiAlias4;
  else throw std::invalid_argument("coverage '" + coverage + "' is not one of hard, aa2, aa4");
  kernels::GridSpec grid{rows, cols, resolution, 0.0, 0.0};
  ops::RasterOp op{ops::ComputeDevice()};
  Tensor out;
  op.run(scene, grid, channels, cov, out);
  return to_numpy(std::move(out.storage()), {channels, rows, cols});
}

// ---- the network
class PyNetwork {
 public:
  PyNetwork(const std::string& preset, const std::optional<std::string>& weights)
      : net_(nn::Network::from_file(nn::network_preset(preset), weights ? *weights : nn::shipped_weights(preset), ops::ComputeDevice())) {}
  py::dict forward(const FloatIn& raster) {
    const Tensor x = to_tensor(raster, "raster");
    if (x.shape()[0] != 1) throw std::invalid_argument("raster: one sample at a time (N = 1)");
    const auto& o = net_.forward(x);
    const int T = net_.config().steps;
    py::dict d;
    std::vector<float> tr = o.trajectory.storage();
    d["trajectory"] = to_numpy(std::move(tr), {T, 3});
    std::vector<float> hm = o.heatmap.storage();
    d["heatmap"] = to_numpy(std::move(hm), {T, o.heatmap.shape()[2], o.heatmap.shape()[3]});
    std::vector<float> oc = o.occupancy.storage();
    d["occupancy"] = to_numpy(std::move(oc), {T, o.occupancy.shape()[2], o.occupancy.shape()[3]});
    return d;
  }
  int steps() const { return net_.config().steps; }

 private:
  nn::Network net_;
};

// ---- the collision map (eq. 1-2) and the point selection
py::dict collision_map(const FloatIn& agent, const FloatIn& static_occupancy, const FloatIn& drivable, const FloatIn& heatmap,
                       const DoubleIn& tau, int collision_points, int heatmap_points) {
  collision::CollisionMapConfig c;
  c.collision_points = collision_points;
  c.heatmap_points = heatmap_points;
  const Tensor a = to_tensor(agent, "agent"), s = to_tensor(static_occupancy, "static"), dr = to_tensor(drivable, "drivable");
  const Tensor h = to_tensor(heatmap, "heatmap");
  const auto t = to_states(tau, "tau", 3);
  if (a.shape()[2] != c.grid.rows || a.shape()[3] != c.grid.cols)
    throw std::invalid_argument("agent: expected " + std::to_string(c.grid.rows) + " x " + std::to_string(c.grid.cols) + " pixels");
  ops::CollisionOps ops{ops::ComputeDevice()};
  collision::CollisionMap m;
  collision::build_collision_map(ops, c, a, s, dr, h, t, m);
  const Shape sh = m.overlap.shape();
  py::dict d;
  d["non_drivable"] = to_numpy(std::move(m.non_drivable.storage()), {sh[1], sh[2], sh[3]});
  d["overlap"] = to_numpy(std::move(m.overlap.storage()), {sh[1], sh[2], sh[3]});
  d["collision_points"] = points_to_numpy(collision::to_solver_points(m.collision, c.grid));
  d["heatmap_points"] = points_to_numpy(collision::to_solver_points(m.heatmap, c.heatmap_grid));
  return d;
}

// ---- the post-solver (eq. 3-5)
py::dict solve(const DoubleIn& initial, const DoubleIn& reference, const std::vector<DoubleIn>& collision_points,
               const std::vector<DoubleIn>& heatmap_points, double dt, double time_limit) {
  solver::Problem p;
  p.dt = dt;
  if (initial.ndim() != 1 || initial.shape(0) != 4) throw std::invalid_argument("initial: expected (x, y, heading, speed)");
  p.initial = {initial.at(0), initial.at(1), initial.at(2), initial.at(3)};
  p.reference = to_states(reference, "reference", 3);
  p.collision = points_from(collision_points, "collision_points");
  p.heatmap = points_from(heatmap_points, "heatmap_points");
  p.collision.resize(p.reference.size());
  p.heatmap.resize(p.reference.size());
  if (const std::string why = solver::validate(p); !why.empty()) throw std::invalid_argument(why);
  solver::SolverOptions o;
  o.time_limit = time_limit;
  const solver::Result r = solver::solve(p, o);
  py::dict d;
  d["status"] = std::string(solver::to_string(r.status));
  d["message"] = r.message;
  d["states"] = states_to_numpy(r.trajectory.states);
  std::vector<double> u;
  for (const auto& [k, a] : r.trajectory.controls) u.insert(u.end(), {k, a});
  d["controls"] = to_numpy(std::move(u), {static_cast<py::ssize_t>(r.trajectory.controls.size()), 2});
  d["iterations"] = r.iterations;
  d["solve_seconds"] = r.solve_seconds;
  return d;
}

// ---- the simulator and the metrics
py::list simulate(Dataset& ds, const std::string& planner, const std::string& challenge, const std::vector<std::string>& tokens,
                  const std::vector<std::string>& options) {
  const sim::Challenge c = sim::parse_challenge(challenge);
  sim::PlannerSettings settings;
  settings.options = options;
  py::list out;
  std::vector<std::string> todo = tokens;
  if (todo.empty())
    for (const auto& r : ds.refs) todo.push_back(r.token);
  for (const std::string& token : todo) {
    const scene::Scenario s = ds.scenario(token);
    const auto map = ds.map(s.map_location);
    auto p = planners::make_planner(planner, settings);
    sim::SimulationHistory h;
    {
      py::gil_scoped_release release;
      h = sim::simulate(s, *map, *p, c);
    }
    py::dict d;
    d["token"] = s.token;
    d["type"] = s.type;
    d["log"] = s.log_name;
    d["failed"] = h.failed;
    d["failure"] = h.failure;
    if (!h.failed) {
      const auto m = metrics::compute_metrics(c, s, *map, h);
      d["score"] = m.score;
      py::dict scores;
      for (const auto& x : m.metrics)
        if (x.score) scores[py::str(x.name)] = *x.score;
      d["metrics"] = scores;
    } else {
      d["score"] = 0.0;
      d["metrics"] = py::dict();
    }
    out.append(d);
  }
  return out;
}

// ---- a planner stepped from Python
scene::ObjectType object_type(const std::string& name) {
  for (int t = 0; t <= static_cast<int>(scene::ObjectType::GenericObject); ++t)
    if (name == scene::category_name(static_cast<scene::ObjectType>(t))) return static_cast<scene::ObjectType>(t);
  throw std::invalid_argument("object type '" + name + "' is not one of vehicle, pedestrian, bicycle, traffic_cone, barrier, czone_sign, generic_object");
}

class PyPlanner {
 public:
  PyPlanner(const std::string& name, const std::string& map_root, const std::string& map_name, const std::vector<std::string>& options)
      : map_(std::make_shared<scene::Map>(nuplan::read_map(map_root, map_name))) {
    sim::PlannerSettings s;
    s.options = options;
    planner_ = planners::make_planner(name, s);
  }
  void initialize(const std::vector<std::int64_t>& route_roadblock_ids, const std::optional<std::vector<double>>& goal) {
    sim::PlannerInitialization init;
    for (auto id : route_roadblock_ids) init.route_roadblock_ids.push_back(id);
    if (goal) {
      if (goal->size() != 3) throw std::invalid_argument("mission_goal: expected (x, y, heading)");
      init.mission_goal = scene::Pose{(*goal)[0], (*goal)[1], (*goal)[2]};
    }
    init.map = map_.get();
    planner_->initialize(init);
    initialized_ = true;
  }
  // ego_history: (N, 9) rows of t_us, x, y, heading, vx, vy, ax, ay, yaw_rate (rear axle,
  // velocities and accelerations in the ego frame), oldest first; objects: one list per
  // history entry of dicts {token, type, x, y, heading, length, width, vx, vy}; lights:
  // (lane_connector_id, 'green' | 'yellow' | 'red' | 'unknown').
  py::array_t<double> compute(int iteration, const DoubleIn& ego_history, const std::vector<std::vector<py::dict>>& objects,
                              const std::vector<std::pair<std::int64_t, std::string>>& lights) {
    if (!initialized_) throw std::runtime_error("planner: call initialize() before compute()");
    if (ego_history.ndim() != 2 || ego_history.shape(1) != 9 || ego_history.shape(0) < 1)
      throw std::invalid_argument("ego_history: expected shape (N >= 1, 9): t_us, x, y, heading, vx, vy, ax, ay, yaw_rate");
    if (objects.size() != static_cast<size_t>(ego_history.shape(0)))
      throw std::invalid_argument("objects: one list per ego_history row (" + std::to_string(ego_history.shape(0)) + "), got " +
                                  std::to_string(objects.size()));
    std::vector<scene::EgoState> egos;
    for (py::ssize_t i = 0; i < ego_history.shape(0); ++i) {
      const double* r = ego_history.data(i, 0);
      scene::EgoState e;
      e.timestamp_us = static_cast<std::int64_t>(r[0]);
      e.rear_axle = {r[1], r[2], r[3]};
      e.vx = r[4], e.vy = r[5], e.ax = r[6], e.ay = r[7], e.yaw_rate = r[8];
      egos.push_back(e);
    }
    std::vector<std::vector<scene::TrackedObject>> obs;
    for (const auto& frame : objects) {
      obs.emplace_back();
      for (const py::dict& o : frame) {
        scene::TrackedObject t;
        t.track_token = o["token"].cast<std::string>();
        t.type = object_type(o["type"].cast<std::string>());
        t.center = {o["x"].cast<double>(), o["y"].cast<double>(), o["heading"].cast<double>()};
        t.length = o["length"].cast<double>(), t.width = o["width"].cast<double>();
        t.vx = o["vx"].cast<double>(), t.vy = o["vy"].cast<double>();
        obs.back().push_back(std::move(t));
      }
    }
    std::vector<scene::TrafficLight> tl;
    for (const auto& [id, status] : lights) {
      const auto s = scene::light_status_from_name(status);
      if (!s) throw std::invalid_argument("light status '" + status + "' is not one of green, yellow, red, unknown");
      tl.push_back({id, *s});
    }
    sim::PlannerInput in;
    in.iteration = iteration;
    in.time_us = egos.back().timestamp_us;
    in.ego_history = egos;
    in.observation_history = obs;
    in.traffic_lights = tl;
    sim::Trajectory t;
    {
      py::gil_scoped_release release;
      t = planner_->compute_trajectory(in);
    }
    std::vector<double> d;
    for (const auto& p : t.points()) d.insert(d.end(), {static_cast<double>(p.time_us), p.rear_axle.x, p.rear_axle.y, p.rear_axle.heading});
    return to_numpy(std::move(d), {static_cast<py::ssize_t>(t.points().size()), 4});
  }
  std::string name() const { return planner_->name(); }

 private:
  std::shared_ptr<scene::Map> map_;
  std::unique_ptr<sim::Planner> planner_;
  bool initialized_ = false;
};

}  // namespace

PYBIND11_MODULE(_hoplan, m) {
  m.doc() = "hoplan: the Imitation with Spatial-Temporal Heatmap planner's stages, nuPlan reader and simulator";

  py::class_<Dataset>(m, "Dataset", "A nuPlan-format dataset (maps/ and data/): its challenge scenarios")
      .def(py::init<const std::string&>(), py::arg("root"))
      .def(
          "scenarios",
          [](const Dataset& d) {
            py::list out;
            for (const auto& r : d.refs) {
              py::dict x;
              x["token"] = r.token, x["type"] = r.type, x["log"] = r.log_name, x["map"] = r.map_name;
              out.append(x);
            }
            return out;
          },
          "The challenge scenarios: dicts of token, type, log, map")
      .def("scenario", &scenario_dict, py::arg("token"),
           "One scenario as logged: token, type, log, map, route_roadblock_ids, mission_goal, and its history (the 21 "
           "samples before iteration 0) and frames, each a dict of ego (t_us, x, y, heading, vx, vy, ax, ay, yaw_rate), "
           "objects and lights as Planner.compute takes them")
      .def_property_readonly("root", [](const Dataset& d) { return d.d.root; })
      .def_property_readonly("maps_root", [](const Dataset& d) { return d.d.maps_root; });

  m.def("rasterize", &rasterize, py::arg("polygons") = std::vector<py::dict>{}, py::arg("polylines") = std::vector<py::dict>{},
        py::arg("boxes") = std::vector<py::dict>{}, py::arg("channels") = 6, py::arg("rows") = 224, py::arg("cols") = 224,
        py::arg("resolution") = 0.5, py::arg("coverage") = "hard",
        "The raster kernel on primitives in metres of the grid's frame (centred on the origin; x up, y left): polygons "
        "{points (N, 2), channel, value}, polylines {points, width, channel, value}, boxes {x, y, heading, length, width, "
        "channel, value}, max-combined -> (channels, rows, cols) float32");
  m.def("features", &features_of, py::arg("dataset"), py::arg("token"), py::arg("iteration") = 0,
        "The 6-channel raster (6, 224, 224) float32 of a scenario at an iteration (docs/conventions.md)");

  py::class_<PyNetwork>(m, "Network", "The hoplan network (CPU); weights default to the model that ships for the preset")
      .def(py::init<const std::string&, const std::optional<std::string>&>(), py::arg("preset") = "hoplan-r18-small",
           py::arg("weights") = py::none())
      .def("forward", &PyNetwork::forward, py::arg("raster"),
           "raster (6, H, W) -> dict of trajectory (T, 3), heatmap (T, 2H, 2W), occupancy (T, H, W)")
      .def_property_readonly("steps", &PyNetwork::steps);

  m.def("collision_map", &collision_map, py::arg("agent"), py::arg("static"), py::arg("drivable"), py::arg("heatmap"), py::arg("tau"),
        py::arg("collision_points") = 128, py::arg("heatmap_points") = 20,
        "Eq. 1-2 and the point selection: agent (T, H, W), static and drivable (H, W), heatmap (T, 2H, 2W), tau (T, 3) -> "
        "dict of non_drivable, overlap (T, H, W) and the per-step (N, 3) collision_points / heatmap_points (x, y, weight)");

  m.def("solve", &solve, py::arg("initial"), py::arg("reference"), py::arg("collision_points") = std::vector<DoubleIn>{},
        py::arg("heatmap_points") = std::vector<DoubleIn>{}, py::arg("dt") = 0.5, py::arg("time_limit") = 0.05,
        "The post-solver (eq. 3-5): initial (x, y, heading, speed), reference (T, 3) -> dict of status, message, states (T+1, 4), "
        "controls (T, 2), iterations, solve_seconds");

  m.def("simulate", &simulate, py::arg("dataset"), py::arg("planner") = "idm", py::arg("challenge") = "cls-nr",
        py::arg("tokens") = std::vector<std::string>{}, py::arg("options") = std::vector<std::string>{},
        "Simulates scenarios (all, or `tokens`) and scores them as nuPlan does: a list of dicts of token, type, log, score, "
        "metrics, failed, failure");

  m.def("planner_names", &planners::planner_names, "The planners hoplan ships");

  py::class_<PyPlanner>(m, "Planner", "One of hoplan's planners on a map, stepped from Python (hoplan.nuplan's devkit planners)")
      .def(py::init<const std::string&, const std::string&, const std::string&, const std::vector<std::string>&>(), py::arg("name"),
           py::arg("map_root"), py::arg("map_name"), py::arg("options") = std::vector<std::string>{})
      .def("initialize", &PyPlanner::initialize, py::arg("route_roadblock_ids"), py::arg("mission_goal") = py::none())
      .def("compute", &PyPlanner::compute, py::arg("iteration"), py::arg("ego_history"), py::arg("objects"), py::arg("lights"),
           "-> (K, 4) rows of t_us, x, y, heading (rear axle), covering now and 8 s")
      .def_property_readonly("name", &PyPlanner::name);
}
