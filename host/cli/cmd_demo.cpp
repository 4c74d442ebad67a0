// hoplan demo: rasterize the built-in demo scene and write it as a PNG (and .npy).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>

#include "host/cli/commands.h"
#include "host/features/demo_scene.h"
#include "host/ops/collision_ops.h"
#include "host/ops/raster_op.h"
#include "host/report/solver_picture.h"
#include "host/eval/synthetic_problems.h"
#include "host/report/raster_image.h"
#include "host/tensor/npy.h"

namespace hoplan::cli {
namespace {

struct DemoArgs {
  GlFlags gl;
  std::string backend = "auto";
  std::string out = "hoplan-demo.png";
  std::string npy;
  std::string solve_png = "hoplan-demo-solve.png";
  int samples = 2;
};

// Steps 1-5 of the collision map and the post-solver on a built-in synthetic scene (a
// parked car ahead that tau ignores), on the same device, with the paper-style picture.
void run_solve_demo(const DemoArgs& a, const ops::ComputeDevice& device) {
  ops::RasterOp raster(device);
  ops::CollisionOps cops(device);
  const eval::SyntheticCase c = eval::make_synthetic_case(1, raster, cops);
  std::size_t n_col = 0;
  for (const auto& l : c.problem.collision) n_col += l.size();
  const solver::Result r = solver::solve(c.problem);
  std::cout << "collision map + post-solver on a synthetic scene (" << c.description << "): map "
            << c.map_seconds * 1e3 << " ms, " << n_col << " collision points; solver " << solver::to_string(r.status)
            << " in " << r.iterations << " iterations, " << r.solve_seconds * 1e3 << " ms, objective "
            << solver::objective(c.problem, r.initial_guess) << " -> " << r.objective << "\n";
  // What the solver did to the plan, on the map: O^ at each knot (>= theta_o: in
  // collision) and the footprint's clearance to non-drivable cells.
  const auto& grid = collision::CollisionMapConfig{}.grid;
  auto worst = [](const std::vector<float>& v) {
    float w = 0.0f;
    for (float x : v) if (std::isfinite(x)) w = std::max(w, x);
    return w;
  };
  auto least = [](const std::vector<double>& v) {
    double w = INFINITY;
    for (double x : v) if (std::isfinite(x)) w = std::min(w, x);
    return w;
  };
  const auto d0 = collision::collision_density(c.map, grid, r.initial_guess.states), d1 = collision::collision_density(c.map, grid, r.trajectory.states);
  int in0 = 0, in1 = 0;
  for (float x : d0) in0 += x >= collision::CollisionMapConfig{}.collision_threshold;
  for (float x : d1) in1 += x >= collision::CollisionMapConfig{}.collision_threshold;
  std::cout << "plan, tau -> solution: knots in collision (O^ >= " << collision::CollisionMapConfig{}.collision_threshold << ") " << in0 << " -> " << in1
            << "; worst knot's O^ " << worst(d0) << " -> " << worst(d1) << "; min clearance to non-drivable cells "
            << least(collision::non_drivable_clearance(c.map, grid, r.initial_guess.states)) << " -> "
            << least(collision::non_drivable_clearance(c.map, grid, r.trajectory.states)) << " m\n";
  report::write_png(a.solve_png, report::solver_picture(c.problem, r));
  std::cout << "wrote " << a.solve_png << " (heatmap points red, collision points yellow, tau grey, solution green)\n";
}

void run_demo(const DemoArgs& a) {
  const auto coverage = static_cast<kernels::Coverage>(a.samples);
  std::string note;
  ops::ComputeDevice device = ops::ComputeDevice::open(ops::parse_backend(a.backend), a.gl.options(), &note);
  if (!note.empty()) std::cout << "note: " << note << "\n";
  std::cout << "backend: " << device.describe() << "\n";

  const kernels::RasterScene scene = features::make_demo_scene();
  ops::RasterOp op(device);
  Tensor raster;
  const auto t0 = std::chrono::steady_clock::now();
  op.run(scene, kernels::kRasterGrid, features::kRasterChannels, coverage, raster);
  const auto t1 = std::chrono::steady_clock::now();
  const auto& prepared = op.last_prepared();
  std::cout << "scene: " << scene.polygons.size() << " polygons, " << scene.polylines.size() << " polylines, "
            << scene.boxes.size() << " boxes -> " << prepared.primitives.size() << " primitives, "
            << prepared.edges.size() << " edges\n"
            << "raster: " << shape_string(raster.shape()) << " at " << kernels::kRasterGrid.resolution << " m/px, "
            << a.samples << "x" << a.samples << " samples per pixel, "
            << std::chrono::duration<double, std::milli>(t1 - t0).count() << " ms (first call, includes setup"
            << (device.uses_gl() ? " and shader compilation" : "") << ")\n";
  for (int c = 0; c < raster.shape()[1]; ++c) {
    double sum = 0;
    for (int y = 0; y < raster.shape()[2]; ++y)
      for (int x = 0; x < raster.shape()[3]; ++x) sum += raster.at(0, c, y, x);
    static const char* names[] = {"ego", "agents", "road", "baselines", "route", "speed"};
    std::cout << "  channel " << c << " " << names[c] << ": sum " << sum << "\n";
  }
  report::write_png(a.out, report::raster_picture(raster));
  std::cout << "wrote " << a.out << " (composite at 2x, then channels 0-5)\n";
  if (!a.npy.empty()) {
    save_npy(a.npy, raster);
    std::cout << "wrote " << a.npy << "\n";
  }
  if (!a.solve_png.empty()) run_solve_demo(a, device);
}

}  // namespace

void add_demo(CLI::App& app) {
  auto* cmd = app.add_subcommand("demo", "Rasterize the built-in demo scene to a PNG");
  auto args = std::make_shared<DemoArgs>();
  args->gl.add_to(*cmd);
  cmd->add_option("--backend", args->backend, "Kernels: auto | cpu | gl (auto: gl on a hardware GPU, else cpu)");
  cmd->add_option("--out", args->out, "PNG to write")->capture_default_str();
  cmd->add_option("--npy", args->npy, "Also write the raster as a [1, 6, 224, 224] float32 .npy");
  cmd->add_option("--solve-png", args->solve_png, "Also run the collision map and post-solver; picture to write ('' skips)")
      ->capture_default_str();
  cmd->add_option("--samples", args->samples, "Samples per pixel axis: 1 (hard), 2 or 4 (anti-aliased)")
      ->check(CLI::IsMember({1, 2, 4}))
      ->capture_default_str();
  cmd->callback([args] { run_demo(*args); });
}

}  // namespace hoplan::cli
