// The Ipopt post-solver: exact derivatives (Ipopt's checker and our own finite
// differences), closed-form optima, obstacle push and heatmap pull, feasibility of every
// result, determinism, time caps and bad input.
#include <gtest/gtest.h>

#include <thread>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>
#include <sstream>

#include "host/solver/post_solver.h"
#include "host/solver/problem_json.h"

namespace hoplan::solver {
namespace {

// 16 steps of 0.5 s along a gentle arc at `speed`, points optional.
Problem arc_problem(double speed = 8.0, double curvature = 0.02, int steps = 16) {
  Problem p;
  p.initial = {0, 0, 0, speed};
  double x = 0, y = 0, psi = 0;
  for (int k = 0; k < steps; ++k) {
    x += speed * std::cos(psi) * p.dt;
    y += speed * std::sin(psi) * p.dt;
    psi += speed * curvature * p.dt;
    p.reference.push_back({x, y, psi, speed});
  }
  p.collision.assign(static_cast<std::size_t>(steps), {});
  p.heatmap.assign(static_cast<std::size_t>(steps), {});
  return p;
}

// Correctness tests must not depend on machine speed (sanitizer builds are ~10x slower):
// a time cap far above any solve here.
SolverOptions roomy() {
  SolverOptions o;
  o.time_limit = 30.0;
  return o;
}

void expect_feasible(const Problem& p, const Result& r) {
  ASSERT_NE(r.status, Status::InvalidInput) << r.message;
  ASSERT_EQ(r.trajectory.states.size(), static_cast<std::size_t>(p.steps() + 1));
  EXPECT_LE(dynamics_residual(p, r.trajectory), 1e-6) << r.message;
  EXPECT_LE(bound_violation(p, r.trajectory), 1e-6) << r.message;
}

TEST(PostSolver, StraightConstantSpeedReferenceIsTheOptimum) {
  // A car at 10 m/s for 0.5 s steps lands 5 m on per step; with no points, zero controls
  // reproduce the reference exactly, so that is the solution.
  Problem p = arc_problem(10.0, 0.0);
  const Result r = solve(p, roomy());
  expect_feasible(p, r);
  EXPECT_EQ(r.status, Status::Solved) << r.message;
  for (int k = 1; k <= 16; ++k) {
    EXPECT_NEAR(r.trajectory.states[static_cast<std::size_t>(k)].x, 5.0 * k, 1e-4);
    EXPECT_NEAR(r.trajectory.states[static_cast<std::size_t>(k)].y, 0.0, 1e-6);
    EXPECT_NEAR(r.trajectory.states[static_cast<std::size_t>(k)].speed, 10.0, 1e-4);
  }
  EXPECT_NEAR(r.objective, 0.0, 1e-8);
}

TEST(PostSolver, NoPointsGivesTheSmoothedReference) {
  // A noisy reference: the solution stays within the noise of it and is smoother.
  Problem p = arc_problem(8.0, 0.03);
  std::mt19937 rng(1);
  std::normal_distribution<double> noise(0.0, 0.3);
  for (auto& s : p.reference) {
    s.x += noise(rng);
    s.y += noise(rng);
  }
  const Result r = solve(p, roomy());
  expect_feasible(p, r);
  EXPECT_TRUE(r.status == Status::Solved || r.status == Status::Acceptable) << r.message;
  double max_dev = 0;
  for (int k = 1; k <= 16; ++k) {
    const auto& s = r.trajectory.states[static_cast<std::size_t>(k)];
    const auto& ref = p.reference[static_cast<std::size_t>(k - 1)];
    max_dev = std::max(max_dev, std::hypot(s.x - ref.x, s.y - ref.y));
  }
  EXPECT_LT(max_dev, 1.5);
  EXPECT_LE(r.objective, objective(p, guess_from_reference(p)) + 1e-9);
}

TEST(PostSolver, ObstaclePointsPushTheTrajectoryClear) {
  // Collision points straddling the reference around x = 24 m: the solution keeps every
  // knot away from them, at the price of some imitation.
  Problem p = arc_problem(8.0, 0.0);
  p.weights.collision = 5.0;
  for (int k = 0; k < 16; ++k) {
    for (double dx : {-0.5, 0.0, 0.5}) p.collision[static_cast<std::size_t>(k)].push_back({24.0 + dx, 0.05, 1.0});
  }
  auto min_distance = [&](const Trajectory& t) {
    double d = 1e9;
    for (int k = 1; k <= 16; ++k)
      for (const auto& q : p.collision[static_cast<std::size_t>(k - 1)])
        d = std::min(d, std::hypot(t.states[static_cast<std::size_t>(k)].x - q.x, t.states[static_cast<std::size_t>(k)].y - q.y));
    return d;
  };
  const Result r = solve(p, roomy());
  expect_feasible(p, r);
  EXPECT_LT(min_distance(r.initial_guess), 0.1);
  EXPECT_GT(min_distance(r.trajectory), 0.4) << r.message;
}

TEST(PostSolver, HeatmapPointsPullTheTrajectory) {
  Problem p = arc_problem(8.0, 0.0);
  p.weights.heatmap = 2.0;
  for (int k = 0; k < 16; ++k) {
    const auto& ref = p.reference[static_cast<std::size_t>(k)];
    p.heatmap[static_cast<std::size_t>(k)].push_back({ref.x, ref.y + 0.25, 1.0});
  }
  const Result r = solve(p, roomy());
  expect_feasible(p, r);
  double mean_y = 0;
  for (int k = 1; k <= 16; ++k) mean_y += r.trajectory.states[static_cast<std::size_t>(k)].y / 16.0;
  EXPECT_GT(mean_y, 0.05) << "the trajectory did not move toward the heatmap points";
}

TEST(PostSolver, IpoptDerivativeCheckerFindsNoErrors) {
  // Points close to the trajectory so the Gaussians' derivatives are exercised.
  Problem p = arc_problem(6.0, 0.05, 8);
  p.weights.sigma_collision = 0.8;
  p.weights.sigma_heatmap = 0.8;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-0.7, 0.7);
  for (int k = 0; k < 8; ++k) {
    const auto& ref = p.reference[static_cast<std::size_t>(k)];
    for (int i = 0; i < 3; ++i) {
      p.collision[static_cast<std::size_t>(k)].push_back({ref.x + u(rng), ref.y + u(rng), 0.5 + 0.1 * i});
      p.heatmap[static_cast<std::size_t>(k)].push_back({ref.x + u(rng), ref.y + u(rng), 0.7});
    }
  }
  for (auto& s : p.reference) s.y += 0.3;  // start away from the optimum: non-zero controls
  SolverOptions o;
  o.derivative_check = true;
  o.max_iterations = 3;
  o.time_limit = 10.0;
  o.ipopt_output_file = (std::filesystem::temp_directory_path() / ("hoplan_dercheck_" + std::to_string(::getpid()))).string();
  solve(p, o);
  std::ifstream f(o.ipopt_output_file);
  std::stringstream log;
  log << f.rdbuf();
  std::filesystem::remove(o.ipopt_output_file);
  ASSERT_NE(log.str().find("Starting derivative checker"), std::string::npos) << "the checker did not run";
  EXPECT_NE(log.str().find("No errors detected by derivative checker"), std::string::npos) << log.str().substr(0, 4000);
}

// The objective Ipopt reports at its solution is the one objective() computes there from
// scratch: the Gaussians the NLP keeps between Ipopt's evaluations at one point
// (GaussianValues) are never those of another point. Problems whose points sit on the
// path, so the line search tries several points an iteration.
TEST(PostSolver, KeptGaussiansAreThoseOfThePointIpoptAsksAbout) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 5; ++trial) {
    Problem p = arc_problem(7.0, 0.03, 16);
    p.weights.collision = 3.0;
    p.weights.heatmap = 1.0;
    for (int k = 0; k < 16; ++k) {
      const auto& ref = p.reference[static_cast<std::size_t>(k)];
      for (int i = 0; i < 6; ++i) {
        p.collision[static_cast<std::size_t>(k)].push_back({ref.x + u(rng), ref.y + u(rng), 1.0});
        p.heatmap[static_cast<std::size_t>(k)].push_back({ref.x + 2.0 * u(rng), ref.y + 2.0 * u(rng), 0.5});
      }
    }
    const Result r = solve(p, roomy());
    ASSERT_TRUE(r.status == Status::Solved || r.status == Status::Acceptable) << r.message;
    EXPECT_GT(r.iterations, 3) << "trial " << trial;
    const double fresh = objective(p, r.trajectory);
    EXPECT_NEAR(r.objective, fresh, 1e-9 * std::max(1.0, std::abs(fresh))) << "trial " << trial;
  }
}

TEST(PostSolver, ObjectiveGradientMatchesFiniteDifferences) {
  // Independent of Ipopt's checker: central differences of objective() against
  // objective_gradient() for every variable, Gaussians active.
  Problem p = arc_problem(7.0, 0.04, 6);
  for (int k = 0; k < 6; ++k) {
    const auto& ref = p.reference[static_cast<std::size_t>(k)];
    p.collision[static_cast<std::size_t>(k)].push_back({ref.x + 0.1, ref.y - 0.15, 1.0});
    p.heatmap[static_cast<std::size_t>(k)].push_back({ref.x - 0.1, ref.y + 0.1, 1.0});
  }
  Trajectory t = guess_from_reference(p);
  for (std::size_t k = 0; k < t.controls.size(); ++k) t.controls[k] = {0.01 * static_cast<double>(k), 0.3 - 0.1 * static_cast<double>(k)};
  const std::vector<double> g = objective_gradient(p, t);
  const int steps = 6;
  ASSERT_EQ(g.size(), static_cast<std::size_t>(6 * steps + 4));
  const double h = 1e-6;
  for (std::size_t i = 0; i < g.size(); ++i) {
    auto bump = [&](double d) {
      Trajectory u = t;
      if (i < static_cast<std::size_t>(4 * (steps + 1))) {
        State& s = u.states[i / 4];
        double* f[] = {&s.x, &s.y, &s.heading, &s.speed};
        *f[i % 4] += d;
      } else {
        auto& c = u.controls[(i - 4 * (steps + 1)) / 2];
        ((i - 4 * (steps + 1)) % 2 == 0 ? c.first : c.second) += d;
      }
      return objective(p, u);
    };
    const double fd = (bump(h) - bump(-h)) / (2 * h);
    EXPECT_NEAR(g[i], fd, 1e-5 * std::max(1.0, std::abs(fd))) << "variable " << i;
  }
}

TEST(PostSolver, EverySolutionIsFeasibleAndDeterministic) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0, 1);
  for (int trial = 0; trial < 20; ++trial) {
    Problem p = arc_problem(2 + 20 * u(rng), 0.06 * (u(rng) - 0.5));
    for (int k = 0; k < 16; ++k) {
      const auto& ref = p.reference[static_cast<std::size_t>(k)];
      for (int i = 0; i < 10; ++i) {
        p.collision[static_cast<std::size_t>(k)].push_back({ref.x + 3 * (u(rng) - 0.5), ref.y + 3 * (u(rng) - 0.5), u(rng)});
        p.heatmap[static_cast<std::size_t>(k)].push_back({ref.x + (u(rng) - 0.5), ref.y + (u(rng) - 0.5), u(rng)});
      }
    }
    const SolverOptions o = roomy();
    const Result a = solve(p, o), b = solve(p, o);
    expect_feasible(p, a);
    ASSERT_EQ(a.status, b.status);
    for (std::size_t k = 0; k < a.trajectory.states.size(); ++k) {
      ASSERT_EQ(a.trajectory.states[k].x, b.trajectory.states[k].x) << "trial " << trial;
      ASSERT_EQ(a.trajectory.states[k].y, b.trajectory.states[k].y);
    }
  }
}

// The envelope LDL^T (the default) and MUMPS under the same Ipopt: the same statuses and
// plans on random problems with collision and heatmap points (the factors round
// differently, so the iterates may part in the last digits, not more).
TEST(PostSolver, EnvelopeLdlAndMumpsGiveTheSamePlans) {
  std::mt19937 rng(23);
  std::uniform_real_distribution<double> u(0, 1);
  int same_iterations = 0;
  const int trials = 30;
  for (int trial = 0; trial < trials; ++trial) {
    Problem p = arc_problem(1 + 20 * u(rng), 0.08 * (u(rng) - 0.5));
    if (trial % 5 == 0) p.initial.speed = 0.0;  // from rest: the speed bounds active
    for (int k = 0; k < 16; ++k) {
      const auto& ref = p.reference[static_cast<std::size_t>(k)];
      for (int i = 0; i < 30; ++i)
        p.collision[static_cast<std::size_t>(k)].push_back({ref.x + 4 * (u(rng) - 0.5), ref.y + 4 * (u(rng) - 0.5), u(rng)});
      for (int i = 0; i < 5; ++i)
        p.heatmap[static_cast<std::size_t>(k)].push_back({ref.x + (u(rng) - 0.5), ref.y + (u(rng) - 0.5), u(rng)});
    }
    SolverOptions envelope = roomy(), mumps = roomy();
    envelope.linear_solver = LinearSolver::Envelope;
    mumps.linear_solver = LinearSolver::Mumps;
    const Result a = solve(p, envelope), b = solve(p, mumps);
    expect_feasible(p, a);
    ASSERT_EQ(a.status, b.status) << "trial " << trial << ": " << a.message << " / " << b.message;
    same_iterations += a.iterations == b.iterations;
    EXPECT_NEAR(a.objective, b.objective, 1e-7 * std::max(1.0, std::abs(b.objective))) << "trial " << trial;
    for (std::size_t k = 0; k < a.trajectory.states.size(); ++k) {
      EXPECT_NEAR(a.trajectory.states[k].x, b.trajectory.states[k].x, 1e-5) << "trial " << trial << " knot " << k;
      EXPECT_NEAR(a.trajectory.states[k].y, b.trajectory.states[k].y, 1e-5) << "trial " << trial << " knot " << k;
      EXPECT_NEAR(a.trajectory.states[k].speed, b.trajectory.states[k].speed, 1e-5) << "trial " << trial << " knot " << k;
    }
  }
  EXPECT_GE(same_iterations, trials * 9 / 10);
}

// A problem started 2 m off its reference, solved under a cap it cannot meet: the result
// is still feasible, is Ipopt's last iterate or the fallback, and names the cap.
void expect_capped(const SolverOptions& o, const std::string& reason) {
  Problem p = arc_problem(12.0, 0.02);
  for (auto& s : p.reference) s.y += 2.0;
  const Result r = solve(p, o);
  expect_feasible(p, r);
  EXPECT_TRUE(r.status == Status::BestIterate || r.status == Status::Fallback) << to_string(r.status);
  EXPECT_NE(r.message.find(reason), std::string::npos) << r.message;
}

// Each thread keeps its Ipopt objects and solves a problem of the last one's structure on
// them (ReOptimizeTNLP), with its own bounds and start; a problem of another structure
// (here another length) gets them built again. Either way the result is the one a fresh
// build gives: the same problem solved after one of its structure and after one of another
// is equal to the bit, also for one whose bounds differ (a 0.5 m/s speed bound from rest).
TEST(PostSolver, ReusedIpoptObjectsGiveTheResultsOfFreshOnes) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0, 1);
  auto with_points = [&](Problem p) {
    for (std::size_t k = 0; k < p.reference.size(); ++k) {
      const auto& ref = p.reference[k];
      for (int i = 0; i < 12; ++i) p.collision[k].push_back({ref.x + 4 * (u(rng) - 0.5), ref.y + 4 * (u(rng) - 0.5), u(rng)});
    }
    return p;
  };
  const Problem first = with_points(arc_problem(9.0, 0.03));
  const Problem again = with_points(arc_problem(6.0, -0.02));
  const Problem shorter = with_points(arc_problem(6.0, -0.02, 12));
  Problem slow = again;
  slow.initial.speed = 0.0;
  slow.bounds.speed = 0.5;
  const SolverOptions o = roomy();
  auto expect_equal = [](const Result& a, const Result& b, const char* what) {
    ASSERT_EQ(a.status, b.status) << what;
    ASSERT_EQ(a.iterations, b.iterations) << what;
    ASSERT_EQ(a.trajectory.states.size(), b.trajectory.states.size()) << what;
    for (std::size_t k = 0; k < a.trajectory.states.size(); ++k) {
      ASSERT_EQ(a.trajectory.states[k].x, b.trajectory.states[k].x) << what << " knot " << k;
      ASSERT_EQ(a.trajectory.states[k].y, b.trajectory.states[k].y) << what << " knot " << k;
      ASSERT_EQ(a.trajectory.states[k].speed, b.trajectory.states[k].speed) << what << " knot " << k;
    }
  };
  solve(shorter, o);
  const Result fresh = solve(again, o);  // after another length: built again
  solve(first, o);
  const Result reused = solve(again, o);  // after the same structure: reused
  expect_feasible(again, reused);
  expect_equal(fresh, reused, "again");
  const Result slow_reused = solve(slow, o);  // other bounds, same structure: reused
  expect_feasible(slow, slow_reused);
  for (const auto& st : slow_reused.trajectory.states) EXPECT_LE(st.speed, 0.5 + 1e-9);
  solve(shorter, o);
  expect_equal(solve(slow, o), slow_reused, "slow");
  expect_equal(solve(again, o), fresh, "again after slow");
}

// Ipopt counts its max_cpu_time from when its objects were built, and a reused build is
// never rebuilt: solves must still end by their own limit after the thread has solved for
// far longer than any one limit (an early version, which kept Ipopt's own limit at 100 of
// ours, stopped every solve after a few seconds of them).
TEST(PostSolver, ReusedIpoptObjectsStillSolveAfterLongUse) {
  const Problem p = arc_problem(8.0, 0.02);
  SolverOptions o;
  // The process's first solve loads and sets up Ipopt and its linear solver: under ASan,
  // beside another test, that alone took over 20 ms before the first iteration. Warm up
  // once with room to spare; the long use below is what this test is about.
  SolverOptions warm_up = o;
  warm_up.time_limit = 2.0;
  ASSERT_GT(solve(p, warm_up).iterations, 0);
  timespec t0{}, t{};
  auto seconds = [](const timespec& a, const timespec& b) {
    return static_cast<double>(b.tv_sec - a.tv_sec) + 1e-9 * static_cast<double>(b.tv_nsec - a.tv_nsec);
  };
  // The limit: 10 warm solves' time, at least 20 ms (this problem takes ~1 ms; a sanitizer
  // build 5-25 ms, more on a loaded host), at most 0.5 s, so the 6 s below are 12+ limits.
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t0);
  ASSERT_EQ(solve(p, warm_up).status, Status::Solved);
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  o.time_limit = std::clamp(10.0 * seconds(t0, t), 0.02, 0.5);
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t0);
  // A solve stopped by its limit must have used it; stops are allowed, but only as
  // hiccups of the machine (a loaded CI host charges a preempted vCPU's time to the thread
  // that ran on it): the early version stopped every solve after the first few seconds, so
  // the later half of the run must solve nearly as often as the first.
  int solves = 0;
  int stopped_first_half = 0, stopped_second_half = 0, solves_first_half = 0;
  bool second_half = false;
  do {
    const Result r = solve(p, o);
    ++solves;
    if (r.status != Status::Solved) {
      ASSERT_GE(r.solve_seconds, o.time_limit) << r.message << " at solve " << solves;
      ++(second_half ? stopped_second_half : stopped_first_half);
    }
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    if (!second_half && seconds(t0, t) >= 3.0) {
      second_half = true;
      solves_first_half = solves;
    }
  } while (seconds(t0, t) < 6.0 && solves < 100000);  // 12-300 limits (the early version failed within 6 s)
  const int solves_second_half = solves - solves_first_half;
  ASSERT_GT(solves_first_half, 10);
  ASSERT_GT(solves_second_half, 10);
  EXPECT_LE(stopped_first_half, solves_first_half / 20) << "of " << solves_first_half << " solves in the first 3 s";
  EXPECT_LE(stopped_second_half, solves_second_half / 20) << "of " << solves_second_half << " solves in the last 3 s";
}

TEST(PostSolver, IterationCapStillReturnsAFeasibleTrajectory) {
  SolverOptions o = roomy();
  o.max_iterations = 1;
  expect_capped(o, "iteration limit");
}

TEST(PostSolver, CpuTimeCapIsHonoured) {
  SolverOptions o;
  o.time_limit = 1e-9;  // no machine meets it: Ipopt stops after its first iteration
  expect_capped(o, "time limit");
}

// Ipopt 3.11 reads its task clock twice per timed task; hoplan's replacement (no system
// call) must be the clock libipopt reaches in a program linking the solver. Without the
// replacement the count stays 0.
TEST(PostSolver, IpoptReadsHoplansTaskClockNotGetrusage) {
  const long before = ipopt_clock_reads();
  const Result r = solve(arc_problem(), roomy());
  ASSERT_EQ(r.status, Status::Solved);
  const long reads = ipopt_clock_reads() - before;
  std::cout << reads << " clock reads over " << r.iterations << " iterations\n";
  EXPECT_GE(reads, 10 * std::max(1, r.iterations));
}

TEST(PostSolver, WarmStartFromAPreviousSolution) {
  Problem p = arc_problem(9.0, 0.03);
  const Result first = solve(p, roomy());
  const Result again = solve(p, roomy(), first.trajectory);
  expect_feasible(p, again);
  // The warm start is the primal point (an interior-point method does not reuse duals):
  // it starts at the optimum's cost and ends there.
  EXPECT_NEAR(objective(p, again.initial_guess), first.objective, 1e-9);
  EXPECT_NEAR(again.objective, first.objective, 1e-6);
  EXPECT_EQ(again.initial_guess.states[5].x, first.trajectory.states[5].x);
}

TEST(PostSolver, BadInputGetsAClearResult) {
  Problem p = arc_problem();
  p.initial.x = NAN;
  Result r = solve(p, roomy());
  EXPECT_EQ(r.status, Status::InvalidInput);
  EXPECT_EQ(r.message, "state: NaN or infinite value");
  p = arc_problem();
  p.collision[3].push_back({1.0, NAN, 1.0});
  r = solve(p, roomy());
  EXPECT_EQ(r.status, Status::InvalidInput);
  EXPECT_EQ(r.message, "collision_points[3][0]: NaN or infinite value");
  p = arc_problem();
  p.heatmap.pop_back();
  EXPECT_EQ(solve(p, roomy()).status, Status::InvalidInput);
  p = arc_problem();
  p.weights.sigma_heatmap = 0;
  EXPECT_EQ(solve(p, roomy()).status, Status::InvalidInput);

  // Initial speed above the bound: feasible, braking toward the bound, and said so.
  p = arc_problem(35.0, 0.0);
  r = solve(p, roomy());
  expect_feasible(p, r);
  EXPECT_NE(r.message.find("above the bound"), std::string::npos) << r.message;
  EXPECT_LT(r.trajectory.states.back().speed, 30.0 + 1e-6);

  // A degenerate reference (all points equal): the ego comes to a stop, feasibly.
  p = arc_problem(5.0, 0.0);
  for (auto& s : p.reference) s = {1.0, 0.0, 0.0, 0.0};
  r = solve(p, roomy());
  expect_feasible(p, r);
  EXPECT_LT(r.trajectory.states.back().speed, 1.0);

  // The fallback on its own is feasible.
  p = arc_problem(20.0, 0.2);
  const Trajectory f = braking_fallback(p);
  EXPECT_LE(dynamics_residual(p, f), 1e-12);
  EXPECT_LE(bound_violation(p, f), 1e-12);
}

}  // namespace
}  // namespace hoplan::solver

namespace hoplan::solver {
namespace {

TEST(ProblemJson, RoundTripAndFieldErrors) {
  Problem p;
  p.initial = {1, 2, 0.1, 5};
  p.reference = {{3, 2, 0.1, 0}, {5, 2.2, 0.12, 0}};
  p.collision = {{{4, 3, 0.5}}, {}};
  p.heatmap = {{}, {{5, 2, 1.0}}};
  p.weights.collision = 0.7;
  const ProblemFile back = parse_problem(problem_to_json(p, {}), "mem");
  EXPECT_EQ(back.problem.reference.size(), 2u);
  EXPECT_DOUBLE_EQ(back.problem.collision[0][0].weight, 0.5);
  EXPECT_DOUBLE_EQ(back.problem.weights.collision, 0.7);
  EXPECT_DOUBLE_EQ(back.problem.initial.speed, 5);

  auto message = [](const char* text) {
    try {
      parse_problem(nlohmann::json::parse(text), "p.json");
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message(R"({"reference": [[1, 0, 0]]})"), "p.json: state: missing");
  EXPECT_EQ(message(R"({"state": {"x": 0, "y": 0, "heading": 0}, "reference": [[1, 0, 0]]})"), "p.json: state.speed: missing");
  EXPECT_EQ(message(R"({"state": {"x": 0, "y": 0, "heading": 0, "speed": "fast"}, "reference": [[1, 0, 0]]})"),
            "p.json: state.speed: expected a number, got string");
  EXPECT_EQ(message(R"({"state": {"x": 0, "y": 0, "heading": 0, "speed": 1}, "reference": [[1, 0, 0], [2, 0]]})"),
            "p.json: reference[1]: expected [x, y, heading]");
  EXPECT_EQ(message(R"({"state": {"x": 0, "y": 0, "heading": 0, "speed": 1}, "reference": [[1, 0, 0]],
                       "collision_points": [[[1, 2, 3]], []]})"),
            "p.json: collision_points: expected an array of 1 lists (one per reference step)");
  EXPECT_EQ(message(R"({"state": {"x": 0, "y": 0, "heading": 0, "speed": 1}, "reference": [[1, 0, 0]],
                       "weights": {"heatmap": null}})"),
            "p.json: weights.heatmap: expected a number, got null");
  EXPECT_THROW(read_problem("/nonexistent/problem.json"), std::runtime_error);
  // Misspelt keys and out-of-range options are named, not ignored.
  const std::string base = R"("state": {"x": 0, "y": 0, "heading": 0, "speed": 1}, "reference": [[1, 0, 0]])";
  auto with = [&](const std::string& extra) { return message(("{" + base + ", " + extra + "}").c_str()); };
  EXPECT_NE(with(R"("weigths": {"heatmap": 1})").find("p.json: weigths: unknown field"), std::string::npos) << with(R"("weigths": {})");
  EXPECT_NE(with(R"("weights": {"sigma_colision": 1})").find("p.json: weights.sigma_colision: unknown field"), std::string::npos);
  EXPECT_EQ(with(R"("options": {"max_iterations": 1e20})"), "p.json: options.max_iterations: must be a whole number in [1, 100000]");
  EXPECT_EQ(with(R"("options": {"max_iterations": -5})"), "p.json: options.max_iterations: must be a whole number in [1, 100000]");
  EXPECT_EQ(with(R"("options": {"time_limit": 0})"), "p.json: options.time_limit: must be a positive number of seconds");
  EXPECT_EQ(with(R"("options": {"tolerance": -1e-6})"), "p.json: options.tolerance: must be positive");
  EXPECT_EQ(with(R"("dt": 0)"), "p.json: dt: must be a positive number of seconds");
  nlohmann::json big = nlohmann::json::parse("{" + base + "}");
  big["reference"] = nlohmann::json::array();
  for (int k = 0; k < 100000; ++k) big["reference"].push_back({k, 0, 0});
  try {
    parse_problem(big, "p.json");
    ADD_FAILURE() << "100 k steps accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()), "p.json: reference: 100000 steps; at most 400");
  }
  // A number beyond double (1e999) is a named JSON error of the file.
  const std::string path = (std::filesystem::temp_directory_path() / ("hoplan_p_" + std::to_string(::getpid()) + ".json")).string();
  std::ofstream(path) << "{" << base << R"(, "dt": 1e999})";
  try {
    read_problem(path);
    ADD_FAILURE() << "1e999 accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path + ": not valid JSON"), std::string::npos) << e.what();
  }
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace hoplan::solver

namespace hoplan::solver {
namespace {

TEST(PostSolver, ConcurrentSolvesAgreeWithSequentialOnes) {
  // Workers of one process solve at once (hoplan simulate --workers N): the results
  // equal one-at-a-time solves, and nothing crashes (MUMPS keeps global state; the
  // envelope LDL^T keeps all of its in Ipopt's per-instance arrays and takes no lock).
  std::vector<Problem> problems;
  for (int i = 0; i < 4; ++i) {
    Problem p;
    p.initial = {0, 0, 0, 8.0};
    for (int k = 1; k <= 16; ++k) p.reference.push_back({4.0 * k, 0.1 * i * k, 0.0, 0.0});
    p.collision.assign(16, {});
    p.heatmap.assign(16, {});
    for (int k = 0; k < 16; ++k) p.collision[static_cast<std::size_t>(k)].push_back({4.0 * (k + 1), 0.4, 0.25});
    problems.push_back(p);
  }
  for (const LinearSolver linear_solver : {LinearSolver::Envelope, LinearSolver::Mumps}) {
  SCOPED_TRACE(to_string(linear_solver));
  SolverOptions o;
  o.time_limit = 30.0;  // so that a loaded machine cannot change a result
  o.linear_solver = linear_solver;
  std::vector<Result> sequential, concurrent(problems.size());
  for (const auto& p : problems) sequential.push_back(solve(p, o));
  for (int round = 0; round < 5; ++round) {
    std::vector<std::thread> threads;
    for (std::size_t i = 0; i < problems.size(); ++i) threads.emplace_back([&, i] { concurrent[i] = solve(problems[i], o); });
    for (auto& t : threads) t.join();
    for (std::size_t i = 0; i < problems.size(); ++i) {
      ASSERT_EQ(concurrent[i].status, sequential[i].status) << "problem " << i << ": " << concurrent[i].message << " / " << sequential[i].message;
      for (std::size_t k = 0; k < sequential[i].trajectory.states.size(); ++k)
        EXPECT_NEAR(concurrent[i].trajectory.states[k].y, sequential[i].trajectory.states[k].y, 1e-9);
    }
  }
  }
}

TEST(PostSolver, ThreadsEndingTogetherLeaveMumpsIntact) {
  // Each worker thread keeps its own Ipopt application, torn down when the thread ends;
  // that teardown is a MUMPS call too. Many short-lived threads ending while others
  // still solve, some with a dedicated application (a journal file), must neither
  // crash (a double free in MUMPS under ASan, as CI once saw) nor change a result.
  const Problem p = arc_problem(6.0, 0.03, 8);
  for (const LinearSolver linear_solver : {LinearSolver::Mumps, LinearSolver::Envelope}) {
  SCOPED_TRACE(to_string(linear_solver));
  SolverOptions o = roomy();
  o.linear_solver = linear_solver;
  const Result sequential = solve(p, o);
  ASSERT_TRUE(sequential.status == Status::Solved || sequential.status == Status::Acceptable) << sequential.message;
  const auto dir = std::filesystem::temp_directory_path() / ("hoplan-mumps-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  for (int round = 0; round < 6; ++round) {
    std::vector<Result> results(8);
    std::vector<std::thread> threads;
    for (std::size_t i = 0; i < results.size(); ++i) {
      threads.emplace_back([&, i] {
        SolverOptions mine = o;
        if (i % 4 == 3) mine.ipopt_output_file = (dir / ("journal-" + std::to_string(i) + ".txt")).string();
        results[i] = solve(p, mine);
      });
    }
    for (auto& t : threads) t.join();
    for (std::size_t i = 0; i < results.size(); ++i) {
      ASSERT_EQ(results[i].status, sequential.status) << "thread " << i << ": " << results[i].message;
      for (std::size_t k = 0; k < sequential.trajectory.states.size(); ++k)
        ASSERT_NEAR(results[i].trajectory.states[k].x, sequential.trajectory.states[k].x, 1e-9);
    }
  }
  std::filesystem::remove_all(dir);
  }
}

}  // namespace
}  // namespace hoplan::solver
