// The hoplan planner: its inputs are the training features, its grids line up, its plan
// reaches the simulator in the global frame at 0.1 s, its steps are timed and named, and
// it drives a real-format scenario in closed loop.
#include <gtest/gtest.h>

#include <thread>

#include <cmath>
#include <filesystem>
#include <numbers>

#include "host/planners/registry.h"
#include "host/features/raster_features.h"
#include "host/nuplan/map_io.h"
#include "host/nuplan/scenarios.h"
#include "host/gl/buffer.h"
#include "host/gl/context.h"
#include "host/planners/hoplan_planner.h"
#include "host/solver/problem_json.h"
#include "host/eval/runner.h"
#include "tests/support/log_history.h"
#include "tests/support/tracked_objects.h"

namespace hoplan::planners {
namespace {

const std::string kMini = HOPLAN_FIXTURES "/nuplan-mini";

struct Mini {
  nuplan::Dataset d = nuplan::open_dataset(kMini);
  scene::Map map{nuplan::read_map(d.maps_root, "us-nv-las-vegas-strip")};
  std::vector<scene::Scenario> scenarios;
  Mini() {
    for (const auto& r : nuplan::find_scenarios(d, nuplan::ScenarioFilter::challenge())) {
      const nuplan::LogReader log(r.db_path);
      scenarios.push_back(nuplan::load_scenario(log, r));
    }
  }
};
const Mini& mini() {
  static const Mini m;
  return m;
}

using test::LogHistory;

HoplanPlannerConfig random_config() {
  HoplanPlannerConfig c;
  c.random_seed = 7;
  return c;
}

TEST(HoplanPlanner, FeaturesAreTheTrainingFeatures) {
  // The raster the planner builds from the history buffer equals the one training builds
  // from the scenario (features::feature_input), bit for bit.
  const auto& s = mini().scenarios.front();
  features::FeatureBuilder builder{ops::ComputeDevice()};
  for (int k : {0, 7, 60}) {
    const LogHistory h(s, k);
    std::vector<scene::Frame> storage;
    const features::FeatureInput planner_in = history_feature_input(h.input, s.route_roadblock_ids, storage);
    ASSERT_EQ(planner_in.past.size(), features::feature_input(s, k).past.size());
    Tensor a, b;
    builder.build(mini().map, planner_in, a);
    builder.build(mini().map, features::feature_input(s, k), b);
    ASSERT_EQ(a.shape(), b.shape());
    EXPECT_EQ(a.storage(), b.storage()) << "iteration " << k;
  }
}

TEST(HoplanPlanner, HistoryInputRejectsMismatchedBuffers) {
  const auto& s = mini().scenarios.front();
  LogHistory h(s, 10);
  h.objects.pop_back();
  h.input.observation_history = h.objects;
  std::vector<scene::Frame> storage;
  EXPECT_THROW(history_feature_input(h.input, s.route_roadblock_ids, storage), std::invalid_argument);
}

TEST(HoplanPlanner, OccupancyLandsOnTheSameMetres) {
  // A pixel of the network's grid at (x, y) = (10.25, -3.25) m lands on the collision
  // grid's pixel of the same point; what the network does not see is zero.
  const kernels::GridSpec& src = kernels::kRasterGrid;
  Tensor occ({1, 2, src.rows, src.cols}, 0.0f);
  int r = 0, c = 0;
  ASSERT_TRUE(src.pixel_of({10.25, -3.25}, r, c));
  occ.at(0, 1, r, c) = 0.75f;
  Tensor out;
  place_on_grid(occ, src, kCollisionGrid, out);
  ASSERT_EQ(out.shape(), (Shape{1, 2, kCollisionGrid.rows, kCollisionGrid.cols}));
  int r2 = 0, c2 = 0;
  ASSERT_TRUE(kCollisionGrid.pixel_of({10.25, -3.25}, r2, c2));
  EXPECT_EQ(out.at(0, 1, r2, c2), 0.75f);
  double sum = 0;
  for (float v : out.storage()) sum += v;
  EXPECT_EQ(sum, 0.75);
  // The collision grid reaches 120 m ahead and 20 m behind; the network 56 m each way.
  EXPECT_DOUBLE_EQ(kCollisionGrid.top_x(), 120.0);
  EXPECT_DOUBLE_EQ(kCollisionGrid.top_x() - kCollisionGrid.rows * kCollisionGrid.resolution, -20.0);
  kernels::GridSpec other = kCollisionGrid;
  other.resolution = 0.25;
  EXPECT_THROW(place_on_grid(occ, src, other, out), std::invalid_argument);
  other = kCollisionGrid;
  other.center_x += 0.1;
  EXPECT_THROW(place_on_grid(occ, src, other, out), std::invalid_argument);
}

TEST(HoplanPlanner, GlobalTrajectoryClosedForm) {
  // 20 m/s straight ahead for 8 s from an ego at (100, 50) heading 90 degrees: at 2 s it
  // is 40 m further north, every 0.1 s a pose, 81 in all.
  solver::Trajectory t;
  for (int k = 0; k <= 16; ++k) t.states.push_back({20.0 * 0.5 * k, 0.0, 0.0, 20.0});
  const scene::Pose ego{100.0, 50.0, M_PI / 2};
  const sim::Trajectory g = to_global_trajectory(ego, 1'000'000, t, 0.5);
  ASSERT_EQ(g.points().size(), 81u);
  EXPECT_EQ(g.start_us(), 1'000'000);
  EXPECT_EQ(g.end_us(), 9'000'000);
  const scene::Pose at2 = g.at(3'000'000);
  EXPECT_NEAR(at2.x, 100.0, 1e-9);
  EXPECT_NEAR(at2.y, 90.0, 1e-9);
  EXPECT_NEAR(at2.heading, M_PI / 2, 1e-12);
  const scene::Pose mid = g.points()[3].rear_axle;  // 0.3 s: between knots, on the line
  EXPECT_NEAR(mid.x, 100.0, 1e-9);
  EXPECT_NEAR(mid.y, 56.0, 1e-9);
  // A turn: the knots are kept exactly.
  for (int k = 1; k <= 16; ++k) t.states[static_cast<std::size_t>(k)].heading = 0.05 * k;
  const sim::Trajectory turn = to_global_trajectory({}, 0, t, 0.5);
  for (int k = 0; k <= 16; ++k) {
    const auto& p = turn.points()[static_cast<std::size_t>(5 * k)].rear_axle;
    EXPECT_NEAR(p.x, t.states[static_cast<std::size_t>(k)].x, 1e-9);
    EXPECT_NEAR(p.heading, t.states[static_cast<std::size_t>(k)].heading, 1e-12);
  }
}

TEST(HoplanPlanner, DecodeRejectsAWrongHead) {
  std::vector<solver::State> tau;
  decode_trajectory(Tensor({1, 48, 1, 1}, 1.0f), tau);
  EXPECT_EQ(tau.size(), 16u);
  EXPECT_THROW(decode_trajectory(Tensor({1, 47, 1, 1}, 1.0f), tau), std::invalid_argument);
}

TEST(HoplanPlanner, StaticObjectsAreTheNonAgents) {
  std::vector<scene::TrackedObject> objs(3);
  objs[0].type = scene::ObjectType::Vehicle;
  objs[1].type = scene::ObjectType::TrafficCone;
  objs[2].type = scene::ObjectType::Barrier;
  objs[2].center = {500.0, 0.0, 0.0};  // beyond the grid
  for (auto& o : objs) o.length = o.width = 1.0;
  objs[1].center = {10.0, 20.0, 0.0};
  kernels::RasterScene out;
  static_object_scene(objs, {10.0, 10.0, M_PI / 2}, kCollisionGrid, out);
  ASSERT_EQ(out.boxes.size(), 1u);
  EXPECT_NEAR(out.boxes[0].center.x, 10.0, 1e-12);  // 10 m ahead of an ego facing north
  EXPECT_NEAR(out.boxes[0].center.y, 0.0, 1e-12);
}

TEST(HoplanPlanner, DrivableAreaHasNoSeams) {
  // Hard coverage: every pixel is either drivable or not, and the ego stands on the road.
  const auto& s = mini().scenarios.front();
  kernels::RasterScene scene;
  drivable_scene(mini().map, features::feature_input(s, 0), kCollisionGrid, scene);
  ASSERT_FALSE(scene.polygons.empty());
  ops::RasterOp raster{ops::ComputeDevice()};
  Tensor d;
  collision::rasterize_plane(raster, scene, kCollisionGrid, d, kernels::Coverage::Hard);
  for (float v : d.storage()) ASSERT_TRUE(v == 0.0f || v == 1.0f) << v;
  int r = 0, c = 0;
  ASSERT_TRUE(kCollisionGrid.pixel_of({0.0, 0.0}, r, c));
  EXPECT_EQ(d.at(0, 0, r, c), 1.0f);
}

TEST(HoplanPlanner, StepIsTimedAndCoversEightSeconds) {
  const auto& s = mini().scenarios.front();
  HoplanPlanner planner(random_config());
  planner.initialize({s.route_roadblock_ids, s.mission_goal, &mini().map});
  const LogHistory h(s, 20);
  const sim::Trajectory t = planner.compute_trajectory(h.input);
  EXPECT_EQ(t.start_us(), h.input.time_us);
  EXPECT_EQ(t.end_us() - t.start_us(), 8'000'000);
  EXPECT_EQ(t.points().size(), 81u);
  EXPECT_NEAR(t.points().front().rear_axle.x, h.input.ego().rear_axle.x, 1e-9);
  const auto* r = planner.last_step_report();
  ASSERT_NE(r, nullptr);
  std::vector<std::string> names;
  for (const auto& [name, sec] : r->stage_seconds) {
    names.push_back(name);
    EXPECT_GE(sec, 0.0);
  }
  EXPECT_EQ(names, (std::vector<std::string>{"features", "network", "non_drivable", "collision_map", "post_solver", "trajectory"}));
  // The post-solver's problem is the network's tau^ with points from both maps.
  const auto& step = planner.last_step();
  EXPECT_EQ(step.problem.reference.size(), 16u);
  EXPECT_EQ(step.problem.collision.size(), 16u);
  EXPECT_EQ(step.map.overlap.shape(), (Shape{1, 16, kCollisionGrid.rows, kCollisionGrid.cols}));
  EXPECT_LE(step.result.max_dynamics_residual, 1e-6);
}

TEST(HoplanPlanner, StepProblemsAreWrittenBesideThePictureAndSolveTheSame) {
  // step_problems=1: a picture step also writes each of its solves' problems, in hoplan
  // solve's format; read back, the first one is the step's problem and solves to its result.
  const auto& s = mini().scenarios.front();
  HoplanPlannerConfig c = random_config();
  apply_planner_option(c, "step_problems=1");
  HoplanPlanner planner(c);
  const std::filesystem::path dir = std::filesystem::path(::testing::TempDir()) / "hoplan_step_problems";
  std::filesystem::remove_all(dir);
  planner.set_step_pictures(dir.string(), 2);
  planner.initialize({s.route_roadblock_ids, s.mission_goal, &mini().map});
  const LogHistory h(s, 20);
  sim::PlannerInput odd = h.input;
  odd.iteration = 3;  // not a picture step: nothing written
  planner.compute_trajectory(odd);
  EXPECT_FALSE(std::filesystem::exists(dir / "step_3.png"));
  EXPECT_FALSE(std::filesystem::exists(dir / "step_3_solve_0.json"));
  sim::PlannerInput even = h.input;
  even.iteration = 4;
  planner.compute_trajectory(even);
  ASSERT_TRUE(std::filesystem::exists(dir / "step_4.png"));
  ASSERT_TRUE(std::filesystem::exists(dir / "step_4_solve_0.json"));
  const solver::ProblemFile f = solver::read_problem((dir / "step_4_solve_0.json").string());
  const solver::Problem& want = planner.last_step().problem;
  ASSERT_EQ(f.problem.reference.size(), want.reference.size());
  ASSERT_EQ(f.problem.collision.size(), want.collision.size());
  for (std::size_t k = 0; k < want.collision.size(); ++k) EXPECT_EQ(f.problem.collision[k].size(), want.collision[k].size()) << k;
  EXPECT_DOUBLE_EQ(f.problem.initial.speed, want.initial.speed);
  EXPECT_DOUBLE_EQ(f.options.time_limit, c.solver.time_limit);
  std::filesystem::remove_all(dir);
}

TEST(HoplanPlanner, WithoutThePostSolverTheNetworksTauIsThePlan) {
  // post_solver=0 (Table 1's rows before "+ post-solver"): at every 0.5 s the plan is
  // tau^'s knot, carried to the global frame; no rule acts.
  const auto& s = mini().scenarios.front();
  HoplanPlannerConfig c = random_config();
  apply_planner_option(c, "post_solver=0");
  EXPECT_FALSE(c.post_solver);
  HoplanPlanner planner(c);
  planner.initialize({s.route_roadblock_ids, s.mission_goal, &mini().map});
  const LogHistory h(s, 20);
  const sim::Trajectory t = planner.compute_trajectory(h.input);
  EXPECT_EQ(t.end_us() - t.start_us(), 8'000'000);
  const auto& tau = planner.last_step().tau;
  ASSERT_EQ(tau.size(), 16u);
  const scene::Pose& ego = h.input.ego().rear_axle;
  for (std::size_t k = 0; k < tau.size(); ++k) {
    const scene::Point want = scene::to_global(ego, {tau[k].x, tau[k].y});
    const scene::Pose got = t.at(t.start_us() + static_cast<std::int64_t>(500000 * (k + 1)));
    EXPECT_NEAR(got.x, want.x, 1e-9) << "knot " << k;
    EXPECT_NEAR(got.y, want.y, 1e-9) << "knot " << k;
    EXPECT_NEAR(scene::wrap_angle(got.heading - (ego.heading + tau[k].heading)), 0.0, 1e-9);
  }
  EXPECT_TRUE(planner.last_step_report()->fallback.empty());
  // Speeds: each knot's distance from the one before over 0.5 s.
  const solver::Trajectory plan = tau_as_plan(h.input.ego(), tau, 0.5);
  ASSERT_EQ(plan.states.size(), 17u);
  EXPECT_NEAR(plan.states[1].speed, std::hypot(tau[0].x, tau[0].y) / 0.5, 1e-12);
  EXPECT_NEAR(plan.states[16].speed, std::hypot(tau[15].x - tau[14].x, tau[15].y - tau[14].y) / 0.5, 1e-12);
}

TEST(HoplanPlanner, SolverFailureFallsBackAndSaysSo) {
  // No time for Ipopt at all: the step still returns a feasible 8 s plan, and its record
  // names the fallback.
  const auto& s = mini().scenarios.front();
  HoplanPlannerConfig c = random_config();
  c.solver.max_iterations = 0;
  HoplanPlanner planner(c);
  planner.initialize({s.route_roadblock_ids, s.mission_goal, &mini().map});
  const LogHistory h(s, 20);
  const sim::Trajectory t = planner.compute_trajectory(h.input);
  EXPECT_EQ(t.end_us() - t.start_us(), 8'000'000);
  const auto* r = planner.last_step_report();
  ASSERT_NE(r, nullptr);
  EXPECT_NE(planner.last_step().result.status, solver::Status::Solved);
  EXPECT_FALSE(r->fallback.empty());
}

TEST(HoplanPlanner, MissingModelFailsNamingIt) {
  HoplanPlannerConfig c;
  c.settings.weights = "/nonexistent/model.safetensors";
  EXPECT_THROW({ HoplanPlanner p(c); }, std::exception);
  c.settings.weights.clear();
  c.settings.backend = "tpu";
  try {
    HoplanPlanner p(c);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("tpu"), std::string::npos);
  }
}

TEST(HoplanPlanner, DrivesClosedLoopWithTheShippedModel) {
  // The shipped model drives a real-format scenario to the end in CLS-NR; every step has
  // its record.
  const auto& s = mini().scenarios.front();
  auto planner = planners::make_planner("hoplan");
  const sim::SimulationHistory h = sim::simulate(s, mini().map, *planner, sim::Challenge::ClosedLoopNonReactive);
  ASSERT_FALSE(h.failed) << h.failure;
  EXPECT_EQ(h.samples.size(), s.frames.size() - 1);
  EXPECT_EQ(h.step_reports.size(), h.samples.size());
}

// A GL planner, or an empty pointer and a test failure naming why no context opened (GL
// tests fail rather than skip).
std::unique_ptr<HoplanPlanner> gl_planner_or_fail(const HoplanPlannerConfig& config) {
  try {
    return std::make_unique<HoplanPlanner>(config);
  } catch (const gl::Unavailable& e) {
    ADD_FAILURE() << "no GL context opened (GL tests fail rather than skip; CI=" << (std::getenv("CI") ? std::getenv("CI") : "unset")
                  << "): " << e.what();
    return nullptr;
  }
}

TEST(HoplanPlanner, GlPlannersKeepToTheirOwnContextAndThread) {
  // A GL planner's context is current on one thread at a time. Two GL planners made on one
  // thread, with different weights, each drive in their own context (the second's being
  // current when the first steps); a planner made on a worker thread drives there (as
  // hoplan simulate's workers make theirs); one used from another thread while its context
  // is current on its own fails with that said, instead of sending its GL calls elsewhere.
  HoplanPlannerConfig a, b;
  a.settings.backend = b.settings.backend = "gl";
  a.solver.time_limit = b.solver.time_limit = 1e9;
  b.random_seed = 5;  // other weights: another tau^
  const std::unique_ptr<HoplanPlanner> first = gl_planner_or_fail(a), second = gl_planner_or_fail(b);
  ASSERT_TRUE(first && second);
  HoplanPlannerConfig cpu_a = a, cpu_b = b;
  cpu_a.settings.backend = cpu_b.settings.backend = "cpu";
  HoplanPlanner on_cpu_a(cpu_a), on_cpu_b(cpu_b);
  const auto& s = mini().scenarios.front();
  const sim::PlannerInitialization init{s.route_roadblock_ids, s.mission_goal, &mini().map};
  for (HoplanPlanner* p : {first.get(), second.get(), &on_cpu_a, &on_cpu_b}) p->initialize(init);
  const LogHistory h(s, 20);
  auto tau_gap = [](const HoplanPlanner& g, const HoplanPlanner& c) {
    double worst = 0.0;
    for (std::size_t k = 0; k < c.last_step().tau.size(); ++k)
      worst = std::max(worst, std::hypot(g.last_step().tau[k].x - c.last_step().tau[k].x, g.last_step().tau[k].y - c.last_step().tau[k].y));
    return worst;
  };
  first->compute_trajectory(h.input);  // `second`'s context was the current one
  second->compute_trajectory(h.input);
  on_cpu_a.compute_trajectory(h.input);
  on_cpu_b.compute_trajectory(h.input);
  EXPECT_LE(tau_gap(*first, on_cpu_a), 1e-3);
  EXPECT_LE(tau_gap(*second, on_cpu_b), 1e-3);
  EXPECT_GT(tau_gap(*first, on_cpu_b), 0.1);  // the two models differ: the check can tell them apart
  first->compute_trajectory(h.input);  // `first`'s context current on this thread again
  std::string error;
  double worker_gap = 1e9;
  std::thread([&] {
    try {
      first->compute_trajectory(h.input);
    } catch (const std::exception& e) {
      error = e.what();
    }
    HoplanPlanner own(a);  // made here, used here
    own.initialize(init);
    own.compute_trajectory(h.input);
    worker_gap = tau_gap(own, on_cpu_a);
  }).join();
  EXPECT_NE(error.find("current on one thread at a time"), std::string::npos) << error;
  EXPECT_LE(worker_gap, 1e-3);
}

TEST(HoplanPlanner, OnGlAStepIsTheCpuStepAndItsMapsStayOnTheDevice) {
  // The planner on the GLSL kernels (llvmpipe here) against the same planner on the CPU
  // kernels, two consecutive steps of a real-format scenario with the shipped model. The
  // raster is the same bits (its kernels are bit-exact); the network's float sums differ
  // in order (occupancy within 1e-4), and so the maps within 1e-4 (O^, a sum over the
  // footprint) and the plan within 5 cm. The solver's CPU-time limit is lifted: under load it
  // would cut one solve and not the other. On the GPU the step stays on the device from the
  // raster to the point selection: only primitives go up (one upload before the network,
  // and one per map built), and only tau^ and, in one read-back per map built, the points
  // (with the map's static part, the stop check's, in the first) come back. A GL planner that keeps its maps on
  // the host reads the raster, the heads and the maps back as well, and must pick the same
  // points from them.
  HoplanPlannerConfig base;
  base.solver.time_limit = 1e9;
  HoplanPlannerConfig on_gl = base;
  on_gl.settings.backend = "gl";
  const std::unique_ptr<HoplanPlanner> gl_planner = gl_planner_or_fail(on_gl), gl_host_maps = gl_planner_or_fail(on_gl);
  ASSERT_TRUE(gl_planner && gl_host_maps);
  std::printf("[ GL       ] %s\n", gl_planner->device().describe().c_str());
  gl_host_maps->keep_maps_on_host(true);
  HoplanPlanner cpu(base);
  const auto& s = mini().scenarios.front();
  for (HoplanPlanner* p : {gl_planner.get(), gl_host_maps.get(), &cpu}) p->initialize({s.route_roadblock_ids, s.mission_goal, &mini().map});
  for (int iteration : {20, 21}) {
    const LogHistory h(s, iteration);
    const gl::TransferCounts t0 = gl::transfer_counts();
    const sim::Trajectory on_device = gl_planner->compute_trajectory(h.input);
    const gl::TransferCounts t1 = gl::transfer_counts();
    gl_host_maps->compute_trajectory(h.input);
    const gl::TransferCounts t2 = gl::transfer_counts();
    const sim::Trajectory on_cpu = cpu.compute_trajectory(h.input);
    const auto& g = gl_planner->last_step();
    const auto& c = cpu.last_step();
    SCOPED_TRACE("iteration " + std::to_string(iteration));
    EXPECT_FALSE(g.map.maps_on_host);
    ASSERT_TRUE(gl_host_maps->last_step().map.maps_on_host);
    // The same raster, bit for bit, where the GL planner reads it back.
    const auto& kept_raster = gl_host_maps->last_step().raster;
    ASSERT_EQ(kept_raster.shape(), c.raster.shape());
    EXPECT_EQ(kept_raster.storage(), c.raster.storage());
    EXPECT_EQ(g.raster.shape(), c.raster.shape());  // shaped, though not read back
    // The maps, where the GL planner that keeps them shows them.
    const auto& kept = gl_host_maps->last_step().map;
    auto max_diff = [](const Tensor& a, const Tensor& b) {
      EXPECT_EQ(a.shape(), b.shape());
      float d = 0.0f;
      for (std::size_t i = 0; i < a.size() && i < b.size(); ++i) d = std::max(d, std::abs(a.storage()[i] - b.storage()[i]));
      return d;
    };
    EXPECT_LE(max_diff(kept.non_drivable, c.map.non_drivable), 1e-4f);
    EXPECT_LE(max_diff(kept.footprints, c.map.footprints), 1e-5f);
    EXPECT_LE(max_diff(kept.overlap, c.map.overlap), 1e-4f);
    EXPECT_EQ(g.map.non_drivable.shape(), c.map.non_drivable.shape());  // shaped, though not read back
    // The stop check's static map, read back with the points: the same bits as the CPU's
    // (a max of bit-exact rasters).
    ASSERT_EQ(gl_planner->static_map().shape(), cpu.static_map().shape());
    EXPECT_EQ(gl_planner->static_map().storage(), cpu.static_map().storage());
    // Read back or left on the device, the same GL maps give the same points, to the bit.
    auto same_points = [](const kernels::PointSelection& a, const kernels::PointSelection& b) {
      if (a.counts != b.counts || a.points.size() != b.points.size()) return false;
      for (std::size_t i = 0; i < a.points.size(); ++i)
        if (a.points[i].pixel != b.points[i].pixel || a.points[i].weight != b.points[i].weight) return false;
      return true;
    };
    EXPECT_TRUE(same_points(g.map.collision, kept.collision));
    EXPECT_TRUE(same_points(g.map.heatmap, kept.heatmap));
    // The same points chosen as on the CPU, the same solve, nearly the same plan.
    EXPECT_EQ(g.map.collision.counts, c.map.collision.counts);
    EXPECT_EQ(g.map.heatmap.counts, c.map.heatmap.counts);
    EXPECT_EQ(g.result.status, c.result.status);
    ASSERT_EQ(on_device.points().size(), on_cpu.points().size());
    double worst = 0.0;
    for (std::size_t k = 0; k < on_cpu.points().size(); ++k)
      worst = std::max(worst, scene::distance(on_device.points()[k].rear_axle.point(), on_cpu.points()[k].rear_axle.point()));
    EXPECT_LE(worst, 0.05);
    // What crossed the bus.
    const std::uint64_t ups = t1.uploads - t0.uploads, up_bytes = t1.upload_bytes - t0.upload_bytes;
    const std::uint64_t downloads = t1.downloads - t0.downloads, bytes = t1.download_bytes - t0.download_bytes;
    const std::uint64_t kept_downloads = t2.downloads - t1.downloads, kept_bytes = t2.download_bytes - t1.download_bytes;
    std::printf("[ GL step  ] iteration %d: uploads %llu (%llu bytes), downloads %llu (%llu bytes); maps kept on the host: "
                "uploads %llu (%llu bytes), downloads %llu (%llu bytes)\n",
                iteration, static_cast<unsigned long long>(ups), static_cast<unsigned long long>(up_bytes),
                static_cast<unsigned long long>(downloads), static_cast<unsigned long long>(bytes),
                static_cast<unsigned long long>(t2.uploads - t1.uploads), static_cast<unsigned long long>(t2.upload_bytes - t1.upload_bytes),
                static_cast<unsigned long long>(kept_downloads), static_cast<unsigned long long>(kept_bytes));
    // Down: tau^ (T x 3 floats), and per map built (the lane's solve may build a second) one
    // read-back of the nearest points and the heatmap's top points together (each an index
    // list, a value list and the counts, at offsets a range binding accepts), the first also
    // carrying the map's static part (one plane of the collision grid) in front of them.
    const std::uint64_t builds = downloads - 1;
    ASSERT_GE(builds, 1u);
    ASSERT_LE(builds, 2u);
    const std::uint64_t steps = static_cast<std::uint64_t>(c.map.non_drivable.shape()[1]);
    const std::uint64_t plane = static_cast<std::uint64_t>(c.map.non_drivable.shape()[2] * c.map.non_drivable.shape()[3]);
    const std::uint64_t align = gl_planner->device().runtime().ssbo_alignment();
    auto aligned = [&](std::uint64_t x) { return (x + align - 1) / align * align; };
    auto slot_end = [&](std::uint64_t from, std::uint64_t count) {
      const std::uint64_t list = 4 * steps * count;
      return aligned(aligned(aligned(from) + list) + list) + 4 * steps;
    };
    auto points_end = [&](std::uint64_t from) {
      return slot_end(slot_end(from, static_cast<std::uint64_t>(base.collision.collision_points)),
                      static_cast<std::uint64_t>(base.collision.heatmap_points));
    };
    const std::uint64_t points = points_end(4 * plane) + (builds - 1) * points_end(0);
    EXPECT_EQ(bytes, 4 * 3 * steps + points);
    // Up: before the network, every scene raster's primitives (the features', the tracked
    // agents', the drivable area's and the static objects'); per map built the footprints'
    // boxes with the anchors. No map, raster or zeros (a map plane alone is 250,880 bytes).
    EXPECT_EQ(ups, 1 + builds);
    EXPECT_LT(up_bytes, 64u * 1024u);
    // The planner that keeps its maps also reads back the raster, the heatmap and the
    // occupancy once, and O_nd, W and O^ at every map it builds (from the same GL maps it
    // builds as many).
    const std::uint64_t heads = cpu.last_outputs().heatmap.size() + cpu.last_outputs().occupancy.size();
    const std::uint64_t per_build = c.map.non_drivable.size() + c.map.footprints.size() + c.map.overlap.size();
    const std::uint64_t kept_builds = (kept_downloads - 4) / 4;
    EXPECT_EQ(kept_builds, builds);
    EXPECT_EQ(kept_downloads, 4 + 4 * kept_builds);
    EXPECT_EQ(kept_bytes, 4 * 3 * steps + 4 * (c.raster.size() + heads) + kept_builds * 4 * per_build + points);
  }
}

}  // namespace
}  // namespace hoplan::planners

namespace hoplan {
namespace {

TEST(HoplanPlanner, PlannerOptionsSetTheirFieldsAndRefuseNonsense) {
  planners::HoplanPlannerConfig c;
  planners::apply_planner_option(c, "heatmap=6.5");
  planners::apply_planner_option(c, "sigma_collision=0.25");
  planners::apply_planner_option(c, "collision_points=64");
  planners::apply_planner_option(c, "collision_threshold=0.2");
  planners::apply_planner_option(c, "time_limit=0.1");
  EXPECT_EQ(c.weights.heatmap, 6.5);
  EXPECT_EQ(c.weights.sigma_collision, 0.25);
  EXPECT_EQ(c.collision.collision_points, 64);
  EXPECT_FLOAT_EQ(c.collision.collision_threshold, 0.2f);
  EXPECT_EQ(c.solver.time_limit, 0.1);
  EXPECT_EQ(c.solver.linear_solver, solver::LinearSolver::Envelope);
  planners::apply_planner_option(c, "linear_solver=mumps");
  EXPECT_EQ(c.solver.linear_solver, solver::LinearSolver::Mumps);
  EXPECT_THROW(planners::apply_planner_option(c, "linear_solver=ma57"), std::invalid_argument);
  planners::apply_planner_option(c, "follow_leads=0");
  planners::apply_planner_option(c, "route_reference=0");
  EXPECT_FALSE(c.lane_past_objects);
  planners::apply_planner_option(c, "lane_past_objects=1");
  EXPECT_TRUE(c.lane_past_objects);
  EXPECT_THROW(planners::apply_planner_option(c, "lane_past_objects=2"), std::invalid_argument);
  planners::apply_planner_option(c, "idm_headway=2");
  planners::apply_planner_option(c, "follow_jerk=0");
  planners::apply_planner_option(c, "map_check_agents=1");
  planners::apply_planner_option(c, "idm_speed=0");
  EXPECT_TRUE(c.speed_choice);
  planners::apply_planner_option(c, "speed_choice=0");
  EXPECT_FALSE(c.speed_choice);
  EXPECT_FALSE(c.lateral_choice);
  EXPECT_FALSE(c.drop_overlapping);
  planners::apply_planner_option(c, "lateral_choice=1");
  planners::apply_planner_option(c, "drop_overlapping=1");
  EXPECT_TRUE(c.lateral_choice);
  EXPECT_TRUE(c.drop_overlapping);
  EXPECT_TRUE(c.curve_speed);
  planners::apply_planner_option(c, "curve_speed=0");
  planners::apply_planner_option(c, "curve_lat_accel=3");
  planners::apply_planner_option(c, "curve_decel=0.5");
  EXPECT_FALSE(c.curve_speed);
  EXPECT_EQ(c.curve_lat_accel, 3.0);
  EXPECT_EQ(c.curve_decel, 0.5);
  EXPECT_THROW(planners::apply_planner_option(c, "curve_decel=0"), std::invalid_argument);
  EXPECT_TRUE(c.lane_change_gap);
  planners::apply_planner_option(c, "lane_change_gap=0");
  planners::apply_planner_option(c, "lane_gap_time=8");
  planners::apply_planner_option(c, "lane_gap_crossing=1000");
  planners::apply_planner_option(c, "lane_gap_hold=0");
  EXPECT_FALSE(c.lane_change_gap);
  EXPECT_EQ(c.lane_change_gap_rule.gap_time, 8.0);
  EXPECT_EQ(c.lane_change_gap_rule.crossing_distance, 1000.0);
  EXPECT_EQ(c.lane_change_gap_rule.hold, 0.0);
  EXPECT_TRUE(c.map_check_agents);
  EXPECT_FALSE(c.idm_speed);
  EXPECT_FALSE(c.follow_leads);
  EXPECT_FALSE(c.route_reference);
  EXPECT_EQ(c.idm.headway, 2.0);
  EXPECT_TRUE(std::isinf(c.follow_jerk));
  EXPECT_FALSE(c.random_seed);
  planners::apply_planner_option(c, "random_weights=7");
  EXPECT_EQ(c.random_seed, 7u);
  EXPECT_FALSE(c.step_problems);
  planners::apply_planner_option(c, "step_problems=1");
  EXPECT_TRUE(c.step_problems);
  for (const char* bad : {"random_weights=1.5", "random_weights=-1", "random_weights=5000000000", "step_problems=2", "follow_leads=0.5", "route_reference=2", "speed_choice=2", "lateral_choice=0.5", "drop_overlapping=3", "lane_change_gap=0.5", "lane_gap_time=1001", "lane_gap_near=2000", "lane_gap_hold=-1", "idm_min_gap=101", "heatmap", "=3", "heatmap=", "heatmap=abc", "heatmap=3x", "heatmap=-1", "heatmap=inf", "sigma_heatmap=0",
                          "collision_points=2.5", "collision_points=0", "collision_threshold=1.5", "nonsense=1"})
    EXPECT_THROW(planners::apply_planner_option(c, bad), std::invalid_argument) << bad;
  try {
    planners::apply_planner_option(c, "lambda_h=3");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("lambda_h"), std::string::npos);
  }
  // The rule-based planners take no options.
  sim::PlannerSettings s;
  s.options = {"heatmap=3"};
  EXPECT_THROW(planners::make_planner("idm", s), std::invalid_argument);
}

}  // namespace
}  // namespace hoplan

namespace hoplan {
namespace {

scene::TrackedObject car_at(double x, double y, double vx, double vy = 0.0) {
  scene::TrackedObject o;
  o.center = {x, y, 0.0};
  o.length = 4.5;
  o.width = 1.8;
  o.vx = vx;
  o.vy = vy;
  return o;
}

std::vector<solver::State> straight_knots(double speed, int n = 16) {
  std::vector<solver::State> k;
  for (int i = 0; i <= n; ++i) k.push_back({speed * 0.5 * i, 0.0, 0.0, speed});
  return k;
}

// Closed form: the ego (rear axle at the origin, front bumper 4.049 m ahead, +0.5 m margin)
// at 5 m/s reaches a stopped car whose rear is at 20 - 2.25 m once x_k >= 13.2 m: knot 6
// (15 m). The same car driving away at 5 m/s is never met; nor is a car closing from
// behind, one in the next lane (3.5 m over: 1.35 + 0.9 < 3.5), or one beyond the 4 s horizon.
// A plan whose knots stop 1 m short of a stopped car, from 6 m/s: the rollout through the
// controller brakes later than the knots and reaches the car while still moving, so the
// check reports a contact the knots' own check does not. The car 6 m farther is clear; a
// stopped ego beside a car is not a contact (nuPlan's stopped ego is never at fault), nor
// is a car behind.
TEST(HoplanPlanner, TrackedContactFindsWhatTheControllerRunsInto) {
  const double v0 = 6.0;
  auto stop_plan = [&](double stop) {  // knots at 0.5 s braking uniformly to `stop` m
    const double decel = v0 * v0 / (2.0 * stop), t_stop = v0 / decel;
    std::vector<solver::State> k;
    for (int i = 0; i <= 16; ++i) {
      const double t = std::min(0.5 * i, t_stop);
      k.push_back({v0 * t - 0.5 * decel * t * t, 0.0, 0.0, std::max(0.0, v0 - decel * t)});
    }
    return k;
  };
  auto global_plan = [](const std::vector<solver::State>& knots) {
    std::vector<sim::TrajectoryPoint> pts;
    for (std::size_t i = 0; i < knots.size(); ++i) pts.push_back({static_cast<std::int64_t>(i) * 500'000, {knots[i].x, 0.0, 0.0}});
    return sim::Trajectory(pts);
  };
  scene::EgoState ego;
  ego.rear_axle = {0.0, 0.0, 0.0};
  ego.vx = v0;
  // The car's rear 1.5 m past where the ego's front bumper (4.049 m ahead) plus the check's
  // 0.5 m stops on a 6 m stop: the knots' check is clear, the rollout is not.
  const double stop = 6.0, rear = stop + scene::kPacifica.front_length + 0.5 + 1.5;
  const std::vector<scene::TrackedObject> car{car_at(rear + 2.25, 0.0, 0.0)};
  EXPECT_FALSE(planners::first_object_contact(ego.rear_axle, stop_plan(stop), car, 0.5));
  const auto contact = planners::tracked_contact(ego, global_plan(stop_plan(stop)), car, 0.5);
  ASSERT_TRUE(contact.has_value());
  EXPECT_GT(contact->arc, stop + 1.5);
  EXPECT_LT(contact->step, 40);
  const std::vector<scene::TrackedObject> farther{car_at(rear + 6.0 + 2.25, 0.0, 0.0)};
  EXPECT_FALSE(planners::tracked_contact(ego, global_plan(stop_plan(stop)), farther, 0.5));
  scene::EgoState stopped = ego;
  stopped.vx = 0.0;
  const std::vector<scene::TrackedObject> touching{car_at(scene::kPacifica.front_length + 2.4, 0.0, 0.0)};
  EXPECT_FALSE(planners::tracked_contact(stopped, global_plan(std::vector<solver::State>(17, solver::State{})), touching, 0.5));
  const std::vector<scene::TrackedObject> behind{car_at(-8.0, 0.0, 12.0)};
  EXPECT_FALSE(planners::tracked_contact(ego, global_plan(stop_plan(stop)), behind, 0.5));
}

TEST(HoplanPlanner, ObjectCheckFindsTheFirstContactAhead) {
  const scene::Pose ego{100.0, 50.0, 0.0};
  const auto knots = straight_knots(5.0);
  auto global = [&](scene::TrackedObject o) {
    o.center.x += ego.x;
    o.center.y += ego.y;
    return o;
  };
  std::vector<scene::TrackedObject> stopped{global(car_at(20.0, 0.0, 0.0))};
  EXPECT_EQ(planners::first_object_contact(ego, knots, stopped, 0.5), std::optional<std::size_t>(6));
  std::vector<scene::TrackedObject> away{global(car_at(20.0, 0.0, 5.0))};
  EXPECT_FALSE(planners::first_object_contact(ego, knots, away, 0.5));
  std::vector<scene::TrackedObject> behind{global(car_at(-8.0, 0.0, 12.0))};
  EXPECT_FALSE(planners::first_object_contact(ego, knots, behind, 0.5));
  std::vector<scene::TrackedObject> next_lane{global(car_at(30.0, 3.5, -5.0))};
  EXPECT_FALSE(planners::first_object_contact(ego, knots, next_lane, 0.5));
  std::vector<scene::TrackedObject> far{global(car_at(60.0, 0.0, 0.0))};
  EXPECT_FALSE(planners::first_object_contact(ego, straight_knots(10.0), far, 0.5));
  // The ego's heading turns the frame: the same stopped car, ego facing north.
  const scene::Pose north{100.0, 50.0, M_PI / 2};
  std::vector<scene::TrackedObject> up{car_at(100.0, 70.0, 0.0)};
  up[0].center.heading = M_PI / 2;
  EXPECT_EQ(planners::first_object_contact(north, knots, up, 0.5), std::optional<std::size_t>(6));
}

// Not by the centre alone (fresh2 9a0cad50): a stopped 11.5 m vehicle alongside, 2.4 m
// to the left, its centre 1.5 m behind the rear axle (behind the rear bumper, 1.127 m back)
// and its front 4.25 m ahead, overlaps the grown footprint (1.1485 + 0.2 + 1.275 > 2.4) at
// the first knot; moved back until its front is behind the rear bumper, it is behind.
TEST(HoplanPlanner, ObjectChecksSeeALongVehicleAlongsideByItsBox) {
  const scene::Pose ego{0.0, 0.0, 0.0};
  scene::TrackedObject truck = car_at(-1.5, 2.4, 0.0);
  truck.length = 11.5;
  truck.width = 2.55;
  EXPECT_FALSE(planners::behind_ego(ego, truck));
  EXPECT_EQ(planners::first_object_contact(ego, straight_knots(2.0), std::vector{truck}, 0.5), std::optional<std::size_t>(1));
  truck.center.x = -1.127 - 5.75 - 0.1;
  EXPECT_TRUE(planners::behind_ego(ego, truck));
  EXPECT_FALSE(planners::first_object_contact(ego, straight_knots(2.0), std::vector{truck}, 0.5));
  // A car in line behind, its centre behind the rear bumper and its front past it (closing
  // from behind, or driving through the ego): behind, as braking does not avoid it.
  const scene::TrackedObject follower = car_at(-3.0, 0.3, 4.0);
  EXPECT_TRUE(planners::behind_ego(ego, follower));
  EXPECT_FALSE(planners::first_object_contact(ego, straight_knots(2.0), std::vector{follower}, 0.5));
}

// A pedestrian crossing 9 m ahead (its box from 8.65 m), 1 m right of the path, at 2 m/s
// to the left: where constant velocity puts it at each knot's time it is out of the path
// (|y| >= 1.3485 + 0.35) whenever the 3 m/s ego's grown front reaches it (knot 3, 4.5 +
// 4.549 m), so only the swept check meets it there: at 0 and 0.5 s it is in the path. A car
// or a bicycle doing the same is not swept.
TEST(HoplanPlanner, ObjectCheckWaitsForACrossingPedestrian) {
  const scene::Pose ego{0.0, 0.0, 0.0};
  scene::TrackedObject ped = car_at(9.0, -1.0, 0.0, 2.0);
  ped.length = ped.width = 0.7;
  ped.type = scene::ObjectType::Pedestrian;
  const auto knots = straight_knots(3.0);
  EXPECT_EQ(planners::first_object_contact(ego, knots, std::vector{ped}, 0.5), std::optional<std::size_t>(3));
  planners::ObjectCheck unswept;
  unswept.pedestrian_swept = false;
  EXPECT_FALSE(planners::first_object_contact(ego, knots, std::vector{ped}, 0.5, unswept));
  ped.type = scene::ObjectType::Vehicle;
  EXPECT_FALSE(planners::first_object_contact(ego, knots, std::vector{ped}, 0.5));
  ped.type = scene::ObjectType::Bicycle;
  EXPECT_FALSE(planners::first_object_contact(ego, knots, std::vector{ped}, 0.5));
}

// For a pedestrian the stop goes short of where the grown footprint first touches, not of
// the touching knot: one standing with its box from 17.75 m is met at knot 6 (15 m) of a
// 5 m/s plan, first touched once s + 4.049 + 0.5 >= 17.75, at s = 13.3 in 0.1 m steps
// from knot 5. A stopped car there keeps the knot's arc.
TEST(HoplanPlanner, ObjectContactArcIsWhereTheFootprintFirstTouchesAPedestrian) {
  const scene::Pose ego{0.0, 0.0, 0.0};
  scene::TrackedObject ped = car_at(18.1, 0.0, 0.0);
  ped.length = ped.width = 0.7;
  ped.type = scene::ObjectType::Pedestrian;
  const auto knots = straight_knots(5.0);
  ASSERT_EQ(planners::first_object_contact(ego, knots, std::vector{ped}, 0.5), std::optional<std::size_t>(6));
  EXPECT_NEAR(planners::first_contact_arc(ego, knots, 6, std::vector{ped}, 0.5), 13.3, 1e-6);
  const std::vector<scene::TrackedObject> stopped{car_at(20.0, 0.0, 0.0)};
  ASSERT_EQ(planners::first_object_contact(ego, knots, stopped, 0.5), std::optional<std::size_t>(6));
  EXPECT_DOUBLE_EQ(planners::first_contact_arc(ego, knots, 6, stopped, 0.5), 15.0);
}

// An agent whose box overlaps the ego's footprint now is dropped (the ego's front bumper is
// 4.049 m ahead of the rear axle: a car centred 6.2 m ahead reaches back to 3.95 m), one
// clear of it by 0.1 m is kept, and so is a static object in the footprint.
TEST(HoplanPlanner, AgentsOverlappingTheEgoAreDroppedForTheRules) {
  const scene::Pose ego{100.0, 50.0, 0.0};
  auto global = [&](scene::TrackedObject o) {
    o.center.x += ego.x;
    o.center.y += ego.y;
    return o;
  };
  std::vector<scene::TrackedObject> objects{global(car_at(6.2, 0.0, 7.0)), global(car_at(6.4, 0.0, 7.0)), global(car_at(1.0, 0.0, 0.0))};
  objects[2].type = scene::ObjectType::TrafficCone;
  std::vector<scene::TrackedObject> kept;
  planners::agents_clear_of_ego(ego, objects, kept);
  ASSERT_EQ(kept.size(), 2u);
  EXPECT_DOUBLE_EQ(kept[0].center.x, 106.4);
  EXPECT_EQ(kept[1].type, scene::ObjectType::TrafficCone);
  // A car passing through a 2 m/s ego at 7 m/s, its centre 1 m ahead of the rear axle: the
  // object check, given it, finds a contact at the first knot; it is dropped.
  const std::vector<scene::TrackedObject> passing{global(car_at(1.0, 0.3, 7.0))};
  EXPECT_EQ(planners::first_object_contact(ego, straight_knots(2.0), passing, 0.5), std::optional<std::size_t>(1));
  planners::agents_clear_of_ego(ego, passing, kept);
  EXPECT_TRUE(kept.empty());
}

}  // namespace
}  // namespace hoplan

namespace hoplan {
namespace {

// stop_along, closed form without a jerk limit: 10 m/s stopping in 25 m is 2 m/s^2, at
// rest after 5 s, 9 m along at 1 s. With 3 m/s^3 from a0 = 0 the stop still lies within
// 25 m (to the integration's few centimetres), its deceleration is larger to make up for
// the ramp, and until the car is at rest no 0.5 s control step changes the acceleration by
// more than 3 m/s^3.
TEST(HoplanPlanner, StopAlongClosedFormAndJerkLimited) {
  solver::Trajectory plan;
  for (int i = 0; i <= 16; ++i) plan.states.push_back({5.0 * i, 0.0, 0.0, 10.0});
  const auto hard = planners::stop_along(plan, 25.0, 5.0, 0.5);
  EXPECT_NEAR(hard.states[2].x, 9.0, 1e-3);
  EXPECT_NEAR(hard.states[2].speed, 8.0, 1e-3);
  EXPECT_NEAR(hard.states[10].x, 25.0, 1e-3);
  EXPECT_NEAR(hard.states[16].x, 25.0, 1e-3);
  EXPECT_NEAR(hard.controls[0].second, -2.0, 1e-3);

  const auto soft = planners::stop_along(plan, 25.0, 5.0, 0.5, 0.0, 3.0);
  EXPECT_LE(soft.states.back().x, 25.0 + 0.05);
  EXPECT_GE(soft.states.back().x, 25.0 - 0.05);
  EXPECT_EQ(soft.states.back().speed, 0.0);
  EXPECT_LT(soft.controls[2].second, -2.0);  // harder than 2 m/s^2 once ramped
  for (std::size_t i = 1; i < soft.states.size(); ++i) EXPECT_LE(soft.states[i].speed, soft.states[i - 1].speed);
  EXPECT_GT(soft.controls[0].second, -1.0);  // the ramp: at most 3 m/s^3 x 0.5 s = -1.5 at its end, -0.75 on average
  // (The ramp is on the way in; the step in which the car comes to rest ends the braking at once.)
  for (std::size_t i = 1; i < soft.controls.size() && soft.states[i + 1].speed > 0.0; ++i)
    EXPECT_LE(std::abs(soft.controls[i].second - soft.controls[i - 1].second) / 0.5, 3.0 + 1e-6) << i;
  // A stop already closer than max_decel allows overshoots at max_decel.
  const auto close = planners::stop_along(plan, 2.0, 5.0, 0.5, 0.0, 3.0);
  EXPECT_GT(close.states.back().x, 2.0);
}

}  // namespace
}  // namespace hoplan

namespace hoplan {
namespace {

// The tracked agents at constant velocity, closed form: a car 10 m ahead at 4 m/s east is
// at 10 + 4 (t + 1) 0.5 m in channel t. A car behind the ego and a static object are left
// out. For an ego facing north, a car 10 m ahead driving east at 4 m/s is 8 m to its right
// at 2 s, heading -90 degrees in the ego frame.
TEST(HoplanPlanner, TrackedAgentsMoveAtConstantVelocity) {
  const scene::Pose ego{100.0, 50.0, 0.0};
  std::vector<scene::TrackedObject> objects{car_at(110.0, 50.0, 4.0), car_at(90.0, 50.0, 10.0), car_at(120.0, 52.0, 0.0)};
  objects[2].type = scene::ObjectType::Barrier;
  kernels::RasterScene scene;
  planners::tracked_agent_scene(objects, ego, planners::kCollisionGrid, 16, 0.5, scene);
  ASSERT_EQ(scene.boxes.size(), 16u);
  for (int t = 0; t < 16; ++t) {
    EXPECT_EQ(scene.boxes[t].channel, t);
    EXPECT_NEAR(scene.boxes[t].center.x, 10.0 + 4.0 * 0.5 * (t + 1), 1e-9);
    EXPECT_NEAR(scene.boxes[t].center.y, 0.0, 1e-9);
  }
  const scene::Pose north{100.0, 50.0, M_PI / 2};
  std::vector<scene::TrackedObject> crossing{car_at(100.0, 60.0, 4.0)};  // 10 m ahead of it, driving east
  planners::tracked_agent_scene(crossing, north, planners::kCollisionGrid, 16, 0.5, scene);
  ASSERT_EQ(scene.boxes.size(), 16u);
  EXPECT_NEAR(scene.boxes[3].center.x, 10.0, 1e-9);
  EXPECT_NEAR(scene.boxes[3].center.y, -8.0, 1e-9);  // east is the ego's right
  EXPECT_NEAR(scene.boxes[3].heading, -M_PI / 2, 1e-9);
}

}  // namespace
}  // namespace hoplan

namespace hoplan {
namespace {

using test::moving_car;

// The lead on a straight plan: the car 30 m ahead in the ego's lane going 5 m/s its way is
// the lead (arc 30, 5 m/s, half length 2.25); of two, the nearer. Not a lead: a car in the
// next lane (3.5 m over: 1.15 + 0.9 + 0.3 < 3.5), an oncoming car on the path, a
// pedestrian, a car behind. On a quarter circle of radius 20 m to the left, a car on the
// arc at 45 degrees heading along it is at arc 20 pi / 4; the ego frame follows the ego.
TEST(HoplanPlanner, LeadOnPlanIsTheNearestCarOnThePathGoingItsWay) {
  const scene::Pose ego{100.0, 50.0, 0.3};
  auto global = [&](double x, double y, double heading, double speed, scene::ObjectType type = scene::ObjectType::Vehicle) {
    const scene::Point p = scene::to_global(ego, scene::Point{x, y});
    return moving_car(p.x, p.y, ego.heading + heading, speed, type);
  };
  const auto knots = straight_knots(10.0);
  const std::vector<scene::TrackedObject> one{global(30.0, 0.0, 0.0, 5.0)};
  const auto lead = planners::lead_on_plan(ego, knots, one);
  ASSERT_TRUE(lead);
  EXPECT_NEAR(lead->arc, 30.0, 1e-9);
  EXPECT_NEAR(lead->speed, 5.0, 1e-9);
  EXPECT_DOUBLE_EQ(lead->half_length, 2.25);
  const std::vector<scene::TrackedObject> two{global(50.0, 0.2, 0.1, 8.0), global(25.0, -0.4, 0.0, 3.0)};
  ASSERT_TRUE(planners::lead_on_plan(ego, knots, two));
  EXPECT_EQ(planners::lead_on_plan(ego, knots, two)->object, 1u);
  EXPECT_FALSE(planners::lead_on_plan(ego, knots, std::vector{global(30.0, 3.5, 0.0, 5.0)}));
  EXPECT_FALSE(planners::lead_on_plan(ego, knots, std::vector{global(30.0, 0.0, M_PI, 5.0)}));
  EXPECT_FALSE(planners::lead_on_plan(ego, knots, std::vector{global(30.0, 0.0, 0.0, 1.0, scene::ObjectType::Pedestrian)}));
  EXPECT_FALSE(planners::lead_on_plan(ego, knots, std::vector{global(-8.0, 0.0, 0.0, 12.0)}));
  // A quarter circle, radius 20 m, centre (0, 20): knots every 5 degrees.
  std::vector<solver::State> turn;
  for (int i = 0; i <= 18; ++i) {
    const double a = M_PI / 36 * i;
    turn.push_back({20.0 * std::sin(a), 20.0 - 20.0 * std::cos(a), a, 5.0});
  }
  const double a45 = M_PI / 4;
  const auto on_arc = planners::lead_on_plan(ego, turn, std::vector{global(20.0 * std::sin(a45), 20.0 - 20.0 * std::cos(a45), a45, 4.0)});
  ASSERT_TRUE(on_arc);
  EXPECT_NEAR(on_arc->arc, 20.0 * a45, 0.05);  // the chord polyline is 0.03 % shorter than the arc
  EXPECT_NEAR(on_arc->speed, 4.0, 0.005);  // along a chord 2.5 degrees off the tangent: 4 cos 2.5 deg
}

solver::Trajectory straight_plan(double speed) {
  solver::Trajectory plan;
  plan.states = straight_knots(speed);
  for (int i = 0; i < 16; ++i) plan.controls.emplace_back(0.0, 0.0);
  return plan;
}

// follow_lead against closed forms. A plan slower than the IDM would go is the plan,
// exactly. A lead far ahead at the plan's speed leaves it (within 0.1 m over 8 s: the
// IDM's interaction term is (16 / 500)^2 of 1 m/s^2). Behind a stopped car whose rear is
// 40 - 2.25 m ahead, at 10 m/s, the ego comes to rest with its front at least the IDM's
// 1 m minimum gap short of it. Behind a car 20 m ahead at 5 m/s the ego, at 10 m/s, falls
// to about 5 m/s with the gap never under 1 m. With a jerk limit of 3 m/s^3 no 0.5 s step
// changes the acceleration by more than 1.5 m/s^2.
TEST(HoplanPlanner, FollowLeadDrivesTheIdmBehindTheLeadNeverAheadOfThePlan) {
  drive::IdmParameters idm;
  idm.target_velocity = 15.0;
  const double front = scene::kPacifica.front_length;
  const auto slow = straight_plan(5.0);
  const auto same = planners::follow_lead(slow, {500.0, 10.0, 2.25, 0}, idm, 0.5);
  for (std::size_t i = 0; i < slow.states.size(); ++i) {
    EXPECT_NEAR(same.states[i].x, slow.states[i].x, 1e-9) << i;
    EXPECT_NEAR(same.states[i].speed, 5.0, 1e-9) << i;
  }
  idm.target_velocity = 10.0;
  const auto plan = straight_plan(10.0);
  const auto far = planners::follow_lead(plan, {500.0, 10.0, 2.25, 0}, idm, 0.5);
  EXPECT_NEAR(far.states.back().x, 80.0, 0.1);

  const auto stop = planners::follow_lead(plan, {40.0, 0.0, 2.25, 0}, idm, 0.5);
  EXPECT_LT(stop.states.back().speed, 0.2);
  const double rest_gap = 40.0 - 2.25 - (stop.states.back().x + front);
  EXPECT_GE(rest_gap, 1.0 - 0.05);
  EXPECT_LE(rest_gap, 4.0);
  for (std::size_t i = 1; i < stop.states.size(); ++i) EXPECT_LE(stop.states[i].speed, stop.states[i - 1].speed + 1e-9) << i;

  const auto behind = planners::follow_lead(plan, {20.0 + front + 2.25, 5.0, 2.25, 0}, idm, 0.5);
  for (std::size_t i = 0; i < behind.states.size(); ++i) {
    const double gap = 20.0 + front + 5.0 * 0.5 * static_cast<double>(i) - (behind.states[i].x + front);
    EXPECT_GE(gap, 1.0) << i;
  }
  EXPECT_NEAR(behind.states.back().speed, 5.0, 1.0);

  const auto smooth = planners::follow_lead(plan, {40.0, 0.0, 2.25, 0}, idm, 0.5, 0.0, 3.0);
  EXPECT_GE(smooth.controls[0].second, -0.9 - 1e-9);  // the ramp in 0.1 s steps: -0.3, ..., -1.5, mean -0.9
  for (std::size_t i = 1; i < smooth.controls.size(); ++i)
    EXPECT_LE(std::abs(smooth.controls[i].second - smooth.controls[i - 1].second), 1.5 + 1e-6) << i;
  EXPECT_LT(smooth.states.back().x + front, 40.0 - 2.25);  // still short of the car
}

}  // namespace
}  // namespace hoplan

namespace hoplan {
namespace {

// snap_to_path on a quarter circle of radius 20 m turning left (a lane at (500, 300)):
// tau^ straight ahead at 5 m/s from the ego at arc 10 m lands knot k at arc 10 + 2.5 k,
// on the circle, heading along it, at tau^'s speed; in the ego frame. Past the lane's end
// (31.4 m), its end.
TEST(HoplanPlanner, SnapToPathKeepsTauProgressOnTheLane) {
  scene::MapData m;
  scene::Lane l;
  l.id = 5;
  l.roadblock_id = 6;
  const scene::Point o{500.0, 300.0};
  for (int d = 0; d <= 90; ++d) {
    const double a = d * M_PI / 180.0;
    l.baseline.push_back(o + scene::Point{20.0 * std::sin(a), 20.0 - 20.0 * std::cos(a)});
  }
  l.polygon = {o + scene::Point{0, -2}, o + scene::Point{22, -2}, o + scene::Point{22, 22}, o + scene::Point{0, 22}};
  m.lanes.push_back(l);
  const scene::Map map(std::move(m));
  const scene::Path path(map, {5});
  const double s0 = 10.0;
  const scene::Pose ego = path.pose(s0);
  const auto snapped = planners::snap_to_path(path, s0, ego, straight_knots(5.0, 16));
  ASSERT_EQ(snapped.size(), 17u);
  for (int k = 0; k <= 8; ++k) {
    const double a = (s0 + 2.5 * k) / 20.0;
    const scene::Point want = scene::to_local(ego, o + scene::Point{20.0 * std::sin(a), 20.0 - 20.0 * std::cos(a)});
    EXPECT_NEAR(snapped[k].x, want.x, 0.02) << k;
    EXPECT_NEAR(snapped[k].y, want.y, 0.02) << k;
    EXPECT_NEAR(snapped[k].heading, a - ego.heading, 0.02) << k;
    EXPECT_EQ(snapped[k].speed, 5.0);
  }
  const scene::Point end = scene::to_local(ego, o + scene::Point{20.0, 20.0});
  EXPECT_NEAR(snapped.back().x, end.x, 0.02);
  EXPECT_NEAR(snapped.back().y, end.y, 0.02);
}

}  // namespace
}  // namespace hoplan

namespace hoplan {
namespace {

// A straight lane along +x through (1000, 2000) + (0, 0.5), from x = -20 to 300.
scene::Map offset_lane_map() {
  scene::MapData m;
  scene::Lane l;
  l.id = 8;
  l.roadblock_id = 9;
  const scene::Point o{1000.0, 2000.5};
  l.baseline = {o + scene::Point{-20, 0}, o + scene::Point{300, 0}};
  l.polygon = {o + scene::Point{-20, -1.75}, o + scene::Point{300, -1.75}, o + scene::Point{300, 1.75}, o + scene::Point{-20, 1.75}};
  m.lanes.push_back(l);
  return scene::Map(std::move(m));
}

// idm_profile, closed forms: at its target speed on a free lane the IDM holds it (a = 0),
// knot k at 10 k dt; before a red stop line 40 m on it comes to rest with its front short
// of the line.
TEST(HoplanPlanner, IdmProfileHoldsItsSpeedAndStopsAtAStopLine) {
  const scene::Map map = offset_lane_map();
  const scene::Path lane(map, {8});
  drive::IdmParameters p;
  p.target_velocity = 10.0;
  const auto free = drive::idm_profile(lane, 20.0, 10.0, {}, {}, p, 0.5, 16);
  ASSERT_EQ(free.arc.size(), 17u);
  for (int k = 0; k <= 16; ++k) {
    EXPECT_NEAR(free.arc[k], 5.0 * k, 1e-9) << k;
    EXPECT_NEAR(free.speed[k], 10.0, 1e-9) << k;
  }
  const auto red = drive::idm_profile(lane, 20.0, 10.0, {}, {60.0}, p, 0.5, 16);
  EXPECT_LT(red.speed.back(), 0.5);
  EXPECT_LE(red.arc.back() + scene::kPacifica.front_length, 40.0 + 0.5);
}

// curve_speed_limit, closed forms: a lane straight for 50 m, then a quarter circle of
// radius 20 m to the left. In the curve the cap is sqrt(lat_max R); before it, what
// braking at `decel` to that takes, sqrt(lat_max R + 2 decel d), d to the first metre
// whose 1.5 m window lies wholly in the curve; none on a straight lane or beyond the horizon.
TEST(HoplanPlanner, CurveSpeedLimitIsTheCurvesLateralAccelerationBrakedTo) {
  constexpr double kR = 20.0, kLat = 2.3, kDecel = 1.0;
  scene::MapData m;
  scene::Lane l;
  l.id = 3;
  l.roadblock_id = 4;
  for (double x = 0.0; x < 50.0; x += 0.25) l.baseline.push_back({x, 0.0});
  for (double a = 0.0; a <= std::numbers::pi / 2 + 1e-9; a += 0.25 / kR) l.baseline.push_back({50.0 + kR * std::sin(a), kR - kR * std::cos(a)});
  l.polygon = {{0, -2}, {72, -2}, {72, 40}, {0, 40}};
  m.lanes.push_back(l);
  const scene::Map map(std::move(m));
  const scene::Path lane(map, {3});
  EXPECT_NEAR(drive::curve_speed_limit(lane, 60.0, kLat, kDecel, 80.0), std::sqrt(kLat * kR), 0.05);
  EXPECT_NEAR(drive::curve_speed_limit(lane, 0.0, kLat, kDecel, 80.0), std::sqrt(kLat * kR + 2.0 * kDecel * 51.0), 0.15);
  EXPECT_NEAR(drive::curve_speed_limit(lane, 30.0, kLat, kDecel, 80.0), std::sqrt(kLat * kR + 2.0 * kDecel * 21.0), 0.15);
  EXPECT_EQ(drive::curve_speed_limit(lane, 0.0, kLat, kDecel, 30.0), INFINITY);
  const scene::Map straight = offset_lane_map();
  EXPECT_EQ(drive::curve_speed_limit(scene::Path(straight, {8}), 20.0, kLat, kDecel, 80.0), INFINITY);
}

// retime_along: a 10 m straight plan in the ego frame (ego at (1000, 2000), heading 0)
// driven at 5 m/s: the knots within its 10 m on its own polyline (y = 0), beyond it on
// along the lane 0.5 m to the left (y = 0.5), every knot at the profile's speed.
TEST(HoplanPlanner, RetimeAlongGoesOnAlongTheLaneBeyondThePlan) {
  const scene::Map map = offset_lane_map();
  const scene::Path lane(map, {8});
  const scene::Pose ego{1000.0, 2000.0, 0.0};
  solver::Trajectory plan;
  for (int i = 0; i <= 16; ++i) plan.states.push_back({0.625 * i, 0.0, 0.0, 1.25});
  for (int i = 0; i < 16; ++i) plan.controls.emplace_back(0.0, 0.0);
  drive::IdmProfile prof;
  for (int k = 0; k <= 16; ++k) {
    prof.arc.push_back(2.5 * k);
    prof.speed.push_back(5.0);
  }
  const auto out = planners::retime_along(plan, lane, ego, prof, 0.5);
  ASSERT_EQ(out.states.size(), 17u);
  for (int k = 1; k <= 16; ++k) {
    EXPECT_NEAR(out.states[k].x, 2.5 * k, 1e-6) << k;
    EXPECT_NEAR(out.states[k].y, 2.5 * k <= 10.0 ? 0.0 : 0.5, 1e-6) << k;
    EXPECT_EQ(out.states[k].speed, 5.0);
  }
  prof.arc.pop_back();
  EXPECT_THROW(planners::retime_along(plan, lane, ego, prof, 0.5), std::invalid_argument);
}

}  // namespace
}  // namespace hoplan
