#include "host/planners/registry.h"
#include "host/eval/runner.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>


#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <cerrno>
#include <cstring>
#include <sstream>
#include <exception>
#include <latch>
#include <thread>

#include "host/io/atomic_file.h"
#include "host/metrics/metrics.h"
#include "host/nuplan/map_io.h"

namespace hoplan::eval {

// The runner drives the simulator throughout: its types unqualified.
using namespace hoplan::sim;

namespace fs = std::filesystem;

std::vector<nuplan::ScenarioRef> shard_slice(std::vector<nuplan::ScenarioRef> refs, int shard, int shards) {
  if (shards < 1 || shard < 1 || shard > shards) throw std::invalid_argument("--shard K/N needs 1 <= K <= N");
  std::sort(refs.begin(), refs.end(), [](const auto& a, const auto& b) { return std::tie(a.log_name, a.token) < std::tie(b.log_name, b.token); });
  std::vector<nuplan::ScenarioRef> out;
  for (size_t i = static_cast<size_t>(shard - 1); i < refs.size(); i += static_cast<size_t>(shards)) out.push_back(refs[i]);
  return out;
}

namespace {

double json_number(double v) { return std::isfinite(v) ? v : (v > 0 ? 1e300 : -1e300); }

nlohmann::json result_json(const nuplan::ScenarioRef& r, Challenge c, const std::string& planner, bool oracle,
                           const SimulationHistory& h, const metrics::ScenarioMetrics* m, const std::string& error, double wall_s) {
  nlohmann::json j;
  j["token"] = r.token;
  j["scenario_type"] = r.type;
  j["log_name"] = r.log_name;
  j["challenge"] = challenge_name(c);
  j["planner"] = planner;
  j["oracle"] = oracle;
  j["succeeded"] = error.empty() && !h.failed;
  j["failure"] = error.empty() ? h.failure : error;
  if (h.failed) j["failed_iteration"] = h.failed_iteration;
  j["score"] = m && error.empty() && !h.failed ? m->score : 0.0;
  j["wall_s"] = wall_s;
  j["history_samples"] = h.samples.size();
  // The simulated ego (rear axle x, y, heading, speed) and every 10th plan, for reports.
  nlohmann::json ego = nlohmann::json::array(), plans = nlohmann::json::object();
  for (const auto& smp : h.samples) {
    ego.push_back({smp.ego.rear_axle.x, smp.ego.rear_axle.y, smp.ego.rear_axle.heading, smp.ego.speed()});
    if (smp.iteration % 10 == 0 && !smp.trajectory.empty()) {
      nlohmann::json pts = nlohmann::json::array();
      for (std::int64_t t = smp.trajectory.start_us(); t <= smp.trajectory.end_us(); t += 500'000) {
        const scene::Pose p = smp.trajectory.at(t);
        pts.push_back({p.x, p.y});
      }
      plans[std::to_string(smp.iteration)] = pts;
    }
  }
  j["ego"] = ego;
  j["plans"] = plans;
  nlohmann::json rt = nlohmann::json::array();
  for (double t : h.planner_runtimes_s) rt.push_back(t);
  j["planner_runtimes_s"] = rt;
  // The learned planner's step record: each stage's time per step, and every fallback.
  if (!h.step_reports.empty()) {
    // Stages in the order they run: [{"stage": name, "seconds": [per step]}, ...].
    nlohmann::json stages = nlohmann::json::array(), fallbacks = nlohmann::json::array();
    for (std::size_t i = 0; i < h.step_reports.size(); ++i) {
      const auto& step = h.step_reports[i];
      for (std::size_t k = 0; k < step.stage_seconds.size(); ++k) {
        if (k >= stages.size()) stages.push_back({{"stage", step.stage_seconds[k].first}, {"seconds", nlohmann::json::array()}});
        stages[k]["seconds"].push_back(step.stage_seconds[k].second);
      }
      if (!step.fallback.empty()) fallbacks.push_back({{"iteration", i}, {"reason", step.fallback}});
    }
    j["planner_stages_s"] = stages;
    j["planner_fallbacks"] = fallbacks;
  }
  if (m && error.empty() && !h.failed) {
    for (const auto& x : m->metrics) {
      j["metric_scores"][x.name] = x.score ? nlohmann::json(*x.score) : nlohmann::json(nullptr);
      for (const auto& [k, v] : x.statistics) j["statistics"][x.name][k] = json_number(v);
    }
    for (const auto& [k, v] : m->series) {
      nlohmann::json a = nlohmann::json::array();
      for (double x : v) a.push_back(std::isnan(x) ? nlohmann::json(nullptr) : nlohmann::json(json_number(x)));
      j["series"][k] = a;
    }
  }
  return j;
}

void write_atomic(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  io::write_file_atomic(p, text);
}

}  // namespace

namespace {

// An exclusive flock on a file in the run directory, held for the run's life.
enum class ResultOnDisk { Missing, Damaged, Failed, Done };

// What a rerun finds at a result's path: a whole result (of this token, with its score)
// is done or failed; anything else is run again.
ResultOnDisk read_result_state(const fs::path& path, const std::string& token) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return ResultOnDisk::Missing;
  try {
    std::ifstream f(path);
    const nlohmann::json j = nlohmann::json::parse(f);
    if (!j.is_object() || j.value("token", std::string()) != token || !j.contains("score") || !j.at("score").is_number() ||
        !j.contains("succeeded") || !j.at("succeeded").is_boolean())
      return ResultOnDisk::Damaged;
    return j.at("succeeded").get<bool>() ? ResultOnDisk::Done : ResultOnDisk::Failed;
  } catch (const std::exception&) {
    return ResultOnDisk::Damaged;
  }
}

class RunLock {
 public:
  explicit RunLock(const fs::path& path) {
    fs::create_directories(path.parent_path());
    fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd_ < 0) throw std::runtime_error(path.string() + ": cannot open the run lock: " + std::strerror(errno));
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
      ::close(fd_);
      throw std::runtime_error(path.parent_path().string() + ": another hoplan simulate of this shard is writing into this run directory (" +
                               path.filename().string() + " is locked); wait for it to finish or use another --out");
    }
  }
  ~RunLock() { ::close(fd_); }
  RunLock(const RunLock&) = delete;
  RunLock& operator=(const RunLock&) = delete;

 private:
  int fd_ = -1;
};

}  // namespace

RunSummary run_benchmark(const RunOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  const RunLock run_lock(fs::path(o.out_dir) / (".lock-" + std::to_string(o.shard) + "-of-" + std::to_string(o.shards)));
  const nuplan::Dataset d = nuplan::open_dataset(o.scenarios_dir);
  RunSummary sum;
  const auto refs = shard_slice(nuplan::find_scenarios(d, o.filter, &sum.unreadable_logs, &sum.dropped_scenarios), o.shard, o.shards);
  struct Job {
    size_t ref;
    Challenge challenge;
  };
  std::vector<Job> jobs;
  for (size_t i = 0; i < refs.size(); ++i)
    for (Challenge c : o.challenges) jobs.push_back({i, c});
  sum.total = static_cast<int>(jobs.size());
  auto path_of = [&](const Job& j) {
    return fs::path(o.out_dir) / "scenarios" / challenge_name(j.challenge) / o.planner_label() / (refs[j.ref].token + ".json");
  };
  // Maps are loaded once per location, shared read-only by all workers.
  std::mutex map_mu, sum_mu;
  std::map<std::string, std::shared_ptr<const scene::Map>> maps;
  auto map_for = [&](const std::string& location) {
    std::lock_guard lock(map_mu);
    auto& m = maps[location];
    if (!m) m = std::make_shared<const scene::Map>(nuplan::read_map(d.maps_root, location));
    return m;
  };
  std::atomic<size_t> next{0};
  std::atomic<int> done{0};
  // One planner per worker, made, used and destroyed on the worker's own thread (a GL
  // planner's context can be current on one thread only), all made before any work so that
  // a planner that cannot be built (a missing model, no GL context) fails the run cleanly.
  const int workers = std::max(1, std::min(o.workers, static_cast<int>(jobs.size())));
  auto run_jobs = [&](Planner* planner) {
    for (size_t k; (k = next++) < jobs.size();) {
      const Job& job = jobs[k];
      const auto& ref = refs[job.ref];
      const fs::path out = path_of(job);
      const ResultOnDisk existing = read_result_state(out, ref.token);
      if (existing == ResultOnDisk::Done || (existing == ResultOnDisk::Failed && !o.retry_failed)) {
        std::lock_guard lock(sum_mu);
        ++sum.skipped;
      } else {
        if (existing == ResultOnDisk::Damaged) {
          std::lock_guard lock(sum_mu);
          ++sum.rerun_damaged;
        }
        const auto s0 = std::chrono::steady_clock::now();
        SimulationHistory h;
        std::unique_ptr<metrics::ScenarioMetrics> m;
        std::string error;
        double metrics_s = 0.0, sim_s = 0.0;
        try {
          const nuplan::LogReader log(ref.db_path);
          const scene::Scenario s = nuplan::load_scenario(log, ref);
          const auto map = map_for(s.map_location);
          planner->set_step_pictures(o.step_pictures_every > 0 ? (fs::path(o.out_dir) / "pictures" / challenge_name(job.challenge) /
                                                                  o.planner_label() / ref.token).string()
                                                             : std::string(),
                                     o.step_pictures_every);
          h = simulate(s, *map, *planner, job.challenge);
          sim_s = static_cast<double>(s.frames.back().timestamp_us - s.frames.front().timestamp_us) * 1e-6;
          if (!h.failed) {
            const auto m0 = std::chrono::steady_clock::now();
            m = std::make_unique<metrics::ScenarioMetrics>(metrics::compute_metrics(job.challenge, s, *map, h));
            metrics_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - m0).count();
          }
        } catch (const std::exception& e) {
          error = e.what();
        }
        const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - s0).count();
        nlohmann::json j = result_json(ref, job.challenge, o.planner_label(), planner->is_oracle(), h, m.get(), error, wall);
        j["metrics_s"] = metrics_s;
        std::string write_error;
        try {
          write_atomic(out, j.dump(1));
        } catch (const std::exception& e) {  // a worker must not terminate the run: count it, name it
          write_error = e.what();
        }
        std::lock_guard lock(sum_mu);
        if (!write_error.empty()) sum.write_errors.push_back(write_error);
        if (!error.empty() || h.failed || !write_error.empty()) ++sum.failed;
        sum.simulated_s += sim_s;
        sum.metrics_s += metrics_s;
        for (double t : h.planner_runtimes_s) sum.planner_s += t;
      }
      const int dn = ++done;
      if (o.progress) {
        std::lock_guard lock(sum_mu);
        o.progress(dn, static_cast<int>(jobs.size()));
      }
    }
  };
  std::vector<std::exception_ptr> build_errors(static_cast<std::size_t>(workers));
  std::latch built(workers), go(1);
  bool abandon = false;  // set before `go` opens
  auto worker = [&](int w) {
    std::unique_ptr<Planner> planner;
    try {
      planner = planners::make_planner(o.planner, o.planner_settings);
    } catch (...) {
      build_errors[static_cast<std::size_t>(w)] = std::current_exception();
    }
    built.count_down();
    go.wait();
    if (!abandon && planner) run_jobs(planner.get());
  };
  std::vector<std::thread> pool;
  for (int w = 0; w < workers; ++w) pool.emplace_back(worker, w);
  built.wait();
  for (const auto& e : build_errors)
    if (e) {
      abandon = true;
      go.count_down();
      for (auto& t : pool) t.join();
      std::rethrow_exception(e);
    }
  try {
    nlohmann::json run;
    run["scenarios_dir"] = fs::absolute(o.scenarios_dir).string();
    run["planner"] = o.planner;
    run["label"] = o.planner_label();
    if (o.planner == "hoplan") {
      run["model"] = o.planner_settings.model;
      run["weights"] = o.planner_settings.weights.empty() ? "shipped" : o.planner_settings.weights;
      run["backend"] = o.planner_settings.backend;
      run["planner_options"] = o.planner_settings.options;
    }
    run["shard"] = std::to_string(o.shard) + "/" + std::to_string(o.shards);
    write_atomic(fs::path(o.out_dir) / "run.json", run.dump(1));
  } catch (...) {  // the workers wait on `go`: release them before the error leaves
    abandon = true;
    go.count_down();
    for (auto& t : pool) t.join();
    throw;
  }
  go.count_down();
  for (auto& t : pool) t.join();
  sum.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return sum;
}

// ---------------------------------------------------------------- tables
namespace {

const std::vector<std::string>& cls_columns() {
  static const std::vector<std::string> c{"no_ego_at_fault_collisions", "time_to_collision_within_bound", "drivable_area_compliance",
                                          "ego_is_comfortable",         "ego_progress_along_expert_route", "ego_is_making_progress",
                                          "speed_limit_compliance",     "driving_direction_compliance"};
  return c;
}
const std::vector<std::string>& ols_columns() {
  static const std::vector<std::string> c{"planner_expert_average_l2_error_within_bound", "planner_expert_final_l2_error_within_bound",
                                          "planner_expert_average_heading_error_within_bound",
                                          "planner_expert_final_heading_error_within_bound", "planner_miss_rate_within_bound"};
  return c;
}

std::string fmt(double v, int prec = 4) { return fixed_decimals(v, prec); }

}  // namespace

std::string fixed_decimals(double v, int decimals) {
  std::ostringstream o;
  o.setf(std::ios::fixed);
  o.precision(decimals);
  o << v;
  return o.str();
}

std::string write_tables(const std::vector<std::string>& run_dirs, const std::string& out_dir) {
  // (challenge, planner) -> token -> result (the first run directory holding it wins).
  std::map<std::pair<std::string, std::string>, std::map<std::string, nlohmann::json>> results;
  for (const auto& dir : run_dirs) {
    const fs::path root = fs::path(dir) / "scenarios";
    if (!fs::is_directory(root)) throw std::invalid_argument(dir + ": not a run directory (no scenarios/)");
    for (const auto& e : fs::recursive_directory_iterator(root)) {
      if (!e.is_regular_file() || e.path().extension() != ".json") continue;
      std::ifstream in(e.path());
      nlohmann::json j;
      try {
        in >> j;
      } catch (const std::exception& ex) {
        throw std::invalid_argument(e.path().string() + ": not valid JSON: " + ex.what());
      }
      // A stray or foreign JSON is named with the field it lacks.
      for (const char* key : {"challenge", "planner", "token", "scenario_type", "log_name", "succeeded", "score", "failure"})
        if (!j.is_object() || !j.contains(key))
          throw std::invalid_argument(e.path().string() + ": not a scenario result (no field '" + key + "')");
      try {
        results[{j.at("challenge").get<std::string>(), j.at("planner").get<std::string>()}].emplace(j.at("token").get<std::string>(), j);
      } catch (const nlohmann::json::exception& ex) {
        throw std::invalid_argument(e.path().string() + ": not a scenario result: " + ex.what());
      }
    }
  }
  fs::create_directories(out_dir);
  std::ostringstream md;
  md << "# hoplan simulation results\n\n";
  // Final scores per planner and challenge.
  std::map<std::string, std::map<std::string, double>> finals;
  for (auto& [key, rows] : results) {
    const auto& [challenge, planner] = key;
    const bool ols = challenge == "open_loop_boxes";
    const auto& cols = ols ? ols_columns() : cls_columns();
    std::ostringstream csv;
    csv << "scenario_type,token,log_name,succeeded,score";
    for (const auto& c : cols) csv << "," << c;
    csv << ",failure\n";
    std::map<std::string, std::vector<const nlohmann::json*>> by_type;
    double total = 0.0;
    int failed = 0;
    for (const auto& [token, j] : rows) {
      by_type[j.at("scenario_type").get<std::string>()].push_back(&j);
      total += j.at("score").get<double>();
      failed += !j.at("succeeded").get<bool>();
      csv << j.at("scenario_type").get<std::string>() << "," << token << "," << j.at("log_name").get<std::string>() << ","
          << (j.at("succeeded").get<bool>() ? 1 : 0) << "," << fmt(j.at("score").get<double>(), 6);
      for (const auto& c : cols) {
        const auto it = j.find("metric_scores");
        csv << "," << (it != j.end() && it->contains(c) && !(*it)[c].is_null() ? fmt((*it)[c].get<double>(), 6) : std::string());
      }
      csv << ",\"" << j.at("failure").get<std::string>() << "\"\n";
    }
    const double final_score = rows.empty() ? 0.0 : total / static_cast<double>(rows.size());
    finals[planner][challenge] = final_score;
    md << "## " << challenge << ", planner " << planner << (rows.begin()->second.value("oracle", false) ? " (oracle)" : "") << "\n\n";
    md << "Final score **" << fmt(final_score) << "** over " << rows.size() << " scenarios (" << failed << " failed, counted as 0).\n\n";
    md << "| scenario type | n | score |";
    for (const auto& c : cols) md << " " << c << " |";
    md << "\n|---|---|---|";
    for (size_t i = 0; i < cols.size(); ++i) md << "---|";
    md << "\n";
    auto row = [&](const std::string& name, const std::vector<const nlohmann::json*>& js) {
      double sc = 0.0;
      std::vector<double> m(cols.size(), 0.0);
      std::vector<int> cnt(cols.size(), 0);
      for (const auto* j : js) {
        sc += j->at("score").get<double>();
        if (const auto it = j->find("metric_scores"); it != j->end())
          for (size_t c = 0; c < cols.size(); ++c)
            if (it->contains(cols[c]) && !(*it)[cols[c]].is_null()) m[c] += (*it)[cols[c]].get<double>(), ++cnt[c];
      }
      md << "| " << name << " | " << js.size() << " | " << fmt(sc / static_cast<double>(js.size())) << " |";
      for (size_t c = 0; c < cols.size(); ++c) md << " " << (cnt[c] ? fmt(m[c] / cnt[c], 3) : "-") << " |";
      md << "\n";
      csv << name << ",,,," << fmt(sc / static_cast<double>(js.size()), 6);
      for (size_t c = 0; c < cols.size(); ++c) csv << "," << (cnt[c] ? fmt(m[c] / cnt[c], 6) : "");
      csv << ",\n";
    };
    std::vector<const nlohmann::json*> all;
    for (const auto& [type, js] : by_type) {
      row(type, js);
      all.insert(all.end(), js.begin(), js.end());
    }
    row("final_score", all);
    write_atomic(fs::path(out_dir) / (challenge + "_" + planner + ".csv"), csv.str());
    md << "\n";
    std::vector<std::string> failures;
    for (const auto& [token, j] : rows)
      if (!j.at("succeeded").get<bool>()) failures.push_back(token + " (" + j.at("scenario_type").get<std::string>() + "): " + j.at("failure").get<std::string>());
    if (!failures.empty()) {
      md << "Failed scenarios:\n\n";
      for (const auto& f : failures) md << "- " << f << "\n";
      md << "\n";
    }
  }
  std::ostringstream head;
  head << "| planner | OLS | CLS-NR | CLS-R |\n|---|---|---|---|\n";
  for (const auto& [planner, by_challenge] : finals) {
    const auto& ch = by_challenge;  // a reference, not a binding: clang before 16 cannot capture bindings
    auto get = [&](const char* c) { return ch.count(c) ? fmt(100.0 * ch.at(c), 2) : std::string("-"); };
    head << "| " << planner << " | " << get("open_loop_boxes") << " | " << get("closed_loop_nonreactive_agents") << " | "
         << get("closed_loop_reactive_agents") << " |\n";
  }
  const std::string text = "# hoplan simulation results\n\nFinal scores (x100, plain mean over all scenarios):\n\n" + head.str() + "\n" +
                           md.str().substr(std::string("# hoplan simulation results\n\n").size());
  write_atomic(fs::path(out_dir) / "summary.md", text);
  return text;
}

}  // namespace hoplan::eval
