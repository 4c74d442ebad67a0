// Simulation against nuplan-devkit's own scores on nuplan-mini, determinism, failing
// planners, and the runner (resume, shards that merge into one run's tables).
#include <gtest/gtest.h>
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>

#include "host/planners/registry.h"
#include "host/metrics/metrics.h"
#include "host/nuplan/map_io.h"
#include "host/nuplan/scenarios.h"
#include "host/planners/planners.h"
#include "host/eval/runner.h"

namespace hoplan::sim {
namespace {

namespace fs = std::filesystem;
// The runner (host/eval) and the planner registry, which these tests drive.
using eval::RunOptions;
using eval::RunSummary;
using eval::run_benchmark;
using eval::shard_slice;
using eval::write_tables;
using planners::make_planner;
const std::string kMini = HOPLAN_FIXTURES "/nuplan-mini";

// The devkit's files come from Python's json: Infinity / NaN literals become null here.
nlohmann::json expected(const std::string& file) {
  std::ifstream in(kMini + "/expected/" + file);
  std::string text((std::istreambuf_iterator<char>(in)), {});
  for (const std::string lit : {"-Infinity", "Infinity", "NaN"})
    for (size_t p; (p = text.find(": " + lit)) != std::string::npos;) text.replace(p + 2, lit.size(), "null");
  return nlohmann::json::parse(text);
}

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

void compare_with_devkit(const std::string& file, Challenge c, const std::string& planner, double score_tol, double final_tol) {
  const auto exp = expected(file);
  double total = 0.0;
  for (const auto& s : mini().scenarios) {
    const nlohmann::json* e = nullptr;
    for (const auto& x : exp["scenarios"])
      if (x["token"] == s.token) e = &x;
    ASSERT_NE(e, nullptr) << s.token;
    auto p = make_planner(planner);
    const auto h = simulate(s, mini().map, *p, c);
    ASSERT_FALSE(h.failed) << h.failure;
    EXPECT_EQ(h.samples.size(), (*e)["history_samples"].get<size_t>());
    const auto m = metrics::compute_metrics(c, s, mini().map, h);
    EXPECT_NEAR(m.score, (*e)["score"].get<double>(), score_tol) << s.type;
    total += m.score;
    for (const auto& [name, value] : (*e)["metric_scores"].items()) {
      if (value.is_null()) continue;
      EXPECT_NEAR(*m.metric(name).score, value.get<double>(), std::max(score_tol * 16.0, 1e-9)) << s.type << " " << name;
    }
    // The expert's progress is pure map geometry: exact.
    EXPECT_NEAR(m.metric("ego_progress_along_expert_route").statistic("expert_total_progress_along_route"),
                (*e)["statistics"]["ego_progress_along_expert_route"]["expert_total_progress_along_route"].get<double>(), 1e-6);
  }
  EXPECT_NEAR(total / static_cast<double>(mini().scenarios.size()), exp["final_score"].get<double>(), final_tol);
}

TEST(DevkitScores, LogReplayClosedLoopNonReactive) {
  // Measured: within 3e-5 per scenario (the ego drives 1.2 cm less over 155 m than the
  // devkit's, see docs/simulation.md); the final score to 1e-4.
  compare_with_devkit("cls_nr_log_future.json", Challenge::ClosedLoopNonReactive, "log_replay", 1e-4, 1e-4);
}

TEST(DevkitScores, LogReplayClosedLoopReactive) {
  compare_with_devkit("cls_r_log_future.json", Challenge::ClosedLoopReactive, "log_replay", 1e-4, 1e-4);
}

TEST(DevkitScores, IdmPlannerClosedLoopNonReactive) {
  // The devkit's IDMPlanner, ported: measured within 1e-9 per scenario (the ego's progress
  // along the route to 0.5 um of 145 m).
  compare_with_devkit("cls_nr_idm.json", Challenge::ClosedLoopNonReactive, "idm", 1e-6, 1e-6);
}

TEST(DevkitScores, LaneIdmPlannerIsNotTheDevkits) {
  // hoplan's earlier IDM (idm_lane) makes more progress: 0.984 against the devkit's 0.978.
  compare_with_devkit("cls_nr_idm.json", Challenge::ClosedLoopNonReactive, "idm_lane", 0.01, 0.01);
}

TEST(Simulation, SameScenarioSamePlannerSameHistoryBitForBit) {
  const auto& s = mini().scenarios[0];
  for (const char* planner : {"idm", "pdm_closed"}) {
    auto a = make_planner(planner), b = make_planner(planner);
    const auto ha = simulate(s, mini().map, *a, Challenge::ClosedLoopReactive);
    const auto hb = simulate(s, mini().map, *b, Challenge::ClosedLoopReactive);
    ASSERT_EQ(ha.samples.size(), hb.samples.size());
    for (size_t k = 0; k < ha.samples.size(); ++k) {
      EXPECT_EQ(ha.samples[k].ego.rear_axle.x, hb.samples[k].ego.rear_axle.x);
      EXPECT_EQ(ha.samples[k].ego.rear_axle.y, hb.samples[k].ego.rear_axle.y);
      EXPECT_EQ(ha.samples[k].ego.vx, hb.samples[k].ego.vx);
      ASSERT_EQ(ha.samples[k].objects.size(), hb.samples[k].objects.size());
      for (size_t o = 0; o < ha.samples[k].objects.size(); ++o) EXPECT_EQ(ha.samples[k].objects[o].center.x, hb.samples[k].objects[o].center.x);
    }
  }
}

class BadPlanner : public Planner {
 public:
  explicit BadPlanner(int mode) : mode_(mode) {}
  std::string name() const override { return "bad"; }
  void initialize(const PlannerInitialization&) override {}
  Trajectory compute_trajectory(const PlannerInput& in) override {
    if (in.iteration == 7 && mode_ == 0) throw std::runtime_error("boom");
    std::vector<TrajectoryPoint> pts{{in.time_us + (mode_ == 2 ? 1 : 0), in.ego().rear_axle}};
    const double horizon = mode_ == 3 ? 4.0 : 8.0;
    for (int k = 1; k <= 16; ++k)
      pts.push_back({in.time_us + static_cast<std::int64_t>(k * horizon / 16 * 1e6), {in.ego().rear_axle.x + k, mode_ == 1 && in.iteration == 3 ? NAN : in.ego().rear_axle.y, 0.0}});
    return Trajectory(pts);
  }

 private:
  int mode_;
};

TEST(Simulation, AFailingPlannerFailsTheScenarioWithReasonAndIteration) {
  const auto& s = mini().scenarios[0];
  const std::pair<int, std::string> cases[] = {{0, "planner threw at iteration 7: boom"},
                                               {1, "planner threw at iteration 3: trajectory: state 1 is not finite"},
                                               {2, "iteration 0: the trajectory does not cover the current time"},
                                               {3, "iteration 0: the trajectory covers only 4"}};
  for (const auto& [mode, message] : cases) {
    BadPlanner p(mode);
    const auto h = simulate(s, mini().map, p, Challenge::ClosedLoopNonReactive);
    EXPECT_TRUE(h.failed) << mode;
    EXPECT_NE(h.failure.find(message), std::string::npos) << h.failure;
  }
}

TEST(Runner, ResumesAndShardsMergeIntoTheTablesOfOneRun) {
  const fs::path base = fs::temp_directory_path() / ("hoplan_runner_" + std::to_string(::getpid()));
  fs::remove_all(base);
  RunOptions o;
  o.planner = "idm";
  o.challenges = {Challenge::ClosedLoopNonReactive, Challenge::OpenLoop};
  o.scenarios_dir = kMini;
  o.workers = 2;
  o.out_dir = (base / "whole").string();
  const RunSummary first = run_benchmark(o);
  EXPECT_EQ(first.total, 6);
  EXPECT_EQ(first.failed, 0);
  EXPECT_EQ(run_benchmark(o).skipped, 6);  // re-running skips what is done
  {
    // ... but not a result that does not read back whole (a truncated write of an older
    // hoplan, a foreign file), nor, with retry_failed, one that failed.
    const fs::path dir = fs::path(o.out_dir) / "scenarios" / "closed_loop_nonreactive_agents" / "idm";
    const fs::path victim = fs::directory_iterator(dir)->path();
    fs::resize_file(victim, fs::file_size(victim) / 2);
    const RunSummary again = run_benchmark(o);
    EXPECT_EQ(again.skipped, 5);
    EXPECT_EQ(again.rerun_damaged, 1);
    std::ifstream f(victim);
    nlohmann::json j = nlohmann::json::parse(f);
    j["succeeded"] = false;
    std::ofstream(victim) << j.dump();
    EXPECT_EQ(run_benchmark(o).skipped, 6);  // a failure stays done unless asked
    o.retry_failed = true;
    EXPECT_EQ(run_benchmark(o).skipped, 5);
    o.retry_failed = false;
    EXPECT_EQ(run_benchmark(o).skipped, 6);  // and it succeeded this time
  }
  const std::string whole = write_tables({o.out_dir}, (base / "whole_tables").string());
  std::vector<std::string> shards;
  for (int k = 1; k <= 2; ++k) {
    o.shard = k, o.shards = 2, o.workers = 1;
    o.out_dir = (base / ("shard" + std::to_string(k))).string();
    run_benchmark(o);
    shards.push_back(o.out_dir);
  }
  const std::string merged = write_tables(shards, (base / "merged_tables").string());
  EXPECT_EQ(merged, whole);
  {
    // The CSV: a header, a row per scenario, per type, and the final score last.
    std::ifstream csv(base / "whole_tables" / "closed_loop_nonreactive_agents_idm.csv");
    std::string line, last;
    int lines = 0;
    while (std::getline(csv, line)) last = line, ++lines;
    EXPECT_EQ(last.rfind("final_score,", 0), 0u) << last;
    EXPECT_GE(lines, 1 + 3 + 1 + 1);
  }
  EXPECT_NE(whole.find("| idm |"), std::string::npos);
  // A failed scenario counts as 0 in the mean and is named, never dropped.
  {
    const fs::path failed = base / "failed" / "scenarios" / "closed_loop_nonreactive_agents" / "idm";
    fs::create_directories(failed);
    nlohmann::json j{{"token", "00000000000000ff"}, {"scenario_type", "following_lane_with_lead"}, {"log_name", "a_log"},
                     {"challenge", "closed_loop_nonreactive_agents"}, {"planner", "idm"}, {"succeeded", false},
                     {"failure", "planner threw at iteration 7: boom"}, {"score", 0.0}};
    std::ofstream(failed / "00000000000000ff.json") << j.dump();
    const std::string with_failure = write_tables({(base / "whole").string(), (base / "failed").string()}, (base / "failed_tables").string());
    // A stray JSON among the results is named with what it lacks.
    std::ofstream(failed / "notes.json") << R"({"todo": "check these"})";
    try {
      write_tables({(base / "failed").string()}, (base / "stray_tables").string());
      ADD_FAILURE() << "a stray JSON was read as a result";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("notes.json: not a scenario result (no field 'challenge')"), std::string::npos) << e.what();
    }
    fs::remove(failed / "notes.json");
    EXPECT_NE(with_failure.find("over 4 scenarios (1 failed, counted as 0)"), std::string::npos) << with_failure;
    EXPECT_NE(with_failure.find("00000000000000ff (following_lane_with_lead): planner threw at iteration 7: boom"), std::string::npos);
  }
  fs::remove_all(base);
}

// Two runs of one shard into one directory: the second is refused by name. A result that
// cannot be written (the challenge's folder is a regular file) is a counted, named failure
// of that scenario, not the end of the process.
TEST(Runner, ASecondRunIntoTheSameDirectoryIsRefusedAndWriteErrorsAreCounted) {
  const fs::path base = fs::temp_directory_path() / ("hoplan_runner_lock_" + std::to_string(::getpid()));
  fs::remove_all(base);
  fs::create_directories(base / "run");
  RunOptions o;
  o.planner = "idm";
  o.challenges = {Challenge::ClosedLoopNonReactive};
  o.scenarios_dir = kMini;
  o.workers = 2;
  o.out_dir = (base / "run").string();
  {
    const int fd = ::open((base / "run" / ".lock-1-of-1").c_str(), O_RDWR | O_CREAT, 0644);
    ASSERT_GE(fd, 0);
    ASSERT_EQ(::flock(fd, LOCK_EX | LOCK_NB), 0);
    try {
      run_benchmark(o);
      ADD_FAILURE() << "a second run was let in";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("another hoplan simulate of this shard is writing into this run directory"), std::string::npos)
          << e.what();
    }
    ::close(fd);
  }
  fs::create_directories(base / "run" / "scenarios");
  std::ofstream(base / "run" / "scenarios" / "closed_loop_nonreactive_agents") << "not a directory";
  const RunSummary s = run_benchmark(o);
  EXPECT_EQ(s.total, 3);
  EXPECT_EQ(s.failed, 3);
  ASSERT_EQ(s.write_errors.size(), 3u);
  EXPECT_NE(s.write_errors[0].find("closed_loop_nonreactive_agents"), std::string::npos) << s.write_errors[0];
  fs::remove_all(base);
}

// A log that cannot be read is named and its scenarios left out; the others are scored.
// With --logs naming only good logs the bad one is not even opened.
TEST(Runner, AnUnreadableLogIsNamedAndTheRestScored) {
  const fs::path base = fs::temp_directory_path() / ("hoplan_runner_badlog_" + std::to_string(::getpid()));
  fs::remove_all(base);
  fs::create_directories(base);
  fs::copy(kMini, base / "data_set", fs::copy_options::recursive);
  fs::path some_log;
  for (const auto& e : fs::recursive_directory_iterator(base / "data_set" / "data"))
    if (e.path().extension() == ".db") some_log = e.path();
  ASSERT_FALSE(some_log.empty());
  std::ofstream(some_log.parent_path() / "0000.broken.db") << "this is not SQLite";
  RunOptions o;
  o.planner = "log_replay";
  o.challenges = {Challenge::OpenLoop};
  o.scenarios_dir = (base / "data_set").string();
  o.out_dir = (base / "run").string();
  const RunSummary s = run_benchmark(o);
  EXPECT_EQ(s.total, 3);
  EXPECT_EQ(s.failed, 0);
  ASSERT_EQ(s.unreadable_logs.size(), 1u);
  EXPECT_NE(s.unreadable_logs[0].find("0000.broken.db"), std::string::npos) << s.unreadable_logs[0];
  o.filter.log_names = {some_log.stem().string()};
  o.out_dir = (base / "run2").string();
  const RunSummary only = run_benchmark(o);
  EXPECT_TRUE(only.unreadable_logs.empty());
  EXPECT_GE(only.total, 1);
  fs::remove_all(base);
}

}  // namespace
}  // namespace hoplan::sim
