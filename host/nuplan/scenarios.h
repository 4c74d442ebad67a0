#pragma once
// Scenario extraction exactly as nuPlan's scenario builder does it (docs/scenario-world.md,
// "nuPlan reader"): tagged lidar_pcs of valid scenes, the filter chain in its order, the 15 s
// window at 10 Hz from 3 s before the tag, the 21-sample history before iteration 0.
#include <optional>
#include <string>
#include <vector>

#include "host/nuplan/log_io.h"
#include "host/scene/scenario.h"

namespace hoplan::nuplan {

struct ScenarioFilter {
  std::vector<std::string> types;   // empty: all tagged types
  std::vector<std::string> tokens;  // empty: any
  std::vector<std::string> log_names;
  std::vector<std::string> map_names;
  std::optional<int> num_scenarios_per_type;
  std::optional<double> timestamp_threshold_s;
  bool remove_invalid_goals = true;
  // The challenge / Val14 filter settings without the token list.
  static ScenarioFilter challenge();
};

struct ScenarioRef {
  std::string db_path;
  std::string log_name;
  std::string token;  // tagged lidar_pc
  std::string type;
  std::string map_name;
  int frame = 0;  // index of the tag in the log's clock
  std::int64_t timestamp_us = 0;
};

// Timing constants of the scenario mapping (all 73 types are 15 s from -3 s).
inline constexpr double kScenarioDurationS = 15.0;
inline constexpr double kScenarioOffsetS = -3.0;
inline constexpr int kDbStepsPerIteration = 2;  // 20 Hz lidar_pc -> 10 Hz iterations
inline constexpr int kHistorySamples = 21;      // before iteration 0 (buffer of 22 with the current)
inline constexpr int kFutureSamples = 80;       // log beyond the window kept for the expert (8 s)

// Candidate scenarios of one log in timestamp order, before the per-type filters.
std::vector<ScenarioRef> tagged_scenarios(const LogReader& log, const ScenarioFilter& filter, std::vector<std::string>* dropped = nullptr);
// The per-type filters (num_scenarios_per_type, timestamp_threshold_s) over all logs.
std::vector<ScenarioRef> apply_type_filters(std::vector<ScenarioRef> all, const ScenarioFilter& filter);
// Loads the scenario's frames (history, 10 Hz window, future), route and goal.
scene::Scenario load_scenario(const LogReader& log, const ScenarioRef& ref);

// A dataset directory: `<root>/maps` (nuPlan maps root) and .db logs anywhere under
// `<root>/data` (or nuPlan's `nuplan-v1.1/splits/*`), sorted by file name.
struct Dataset {
  std::string root;
  std::string maps_root;
  std::vector<std::string> logs;
};
Dataset open_dataset(const std::string& root);
// Logs the filter's log_names leave out are not opened. A log that cannot be opened or read
// (truncated, not SQLite, a missing table...) throws, or, given `unreadable`, is listed there
// ("path: why") and the others are searched. Given `dropped`, each scenario the filter's
// rules leave out that it would otherwise hold is named there with the rule ("log: token
// (type): why"; today remove_invalid_goals: the scene's goal ego_pose is missing). A token
// found in two logs (a log copied under a second name) throws, naming both.
std::vector<ScenarioRef> find_scenarios(const Dataset& dataset, const ScenarioFilter& filter,
                                        std::vector<std::string>* unreadable = nullptr, std::vector<std::string>* dropped = nullptr);

// The scenario with this token, whatever its goal; throws std::invalid_argument
// "<dataset root>: no scenario with token <token>" when there is none.
scene::Scenario load_scenario_by_token(const Dataset& dataset, const std::string& root, const std::string& token);

}  // namespace hoplan::nuplan
