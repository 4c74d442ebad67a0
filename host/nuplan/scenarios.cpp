#include "host/nuplan/scenarios.h"

#include <algorithm>
#include <filesystem>
#include <map>
#include <set>

namespace hoplan::nuplan {

ScenarioFilter ScenarioFilter::challenge() {
  ScenarioFilter f;
  f.types = scene::val14_scenario_types();
  f.remove_invalid_goals = true;
  return f;
}

namespace {
bool allowed(const std::vector<std::string>& set, const std::string& v) {
  return set.empty() || std::find(set.begin(), set.end(), v) != set.end();
}
}  // namespace

std::vector<ScenarioRef> tagged_scenarios(const LogReader& log, const ScenarioFilter& filter, std::vector<std::string>* dropped) {
  std::vector<ScenarioRef> out;
  const std::string log_name = std::filesystem::path(log.path()).stem().string();
  if (!allowed(filter.log_names, log_name) || !allowed(filter.map_names, log.info().map_version)) return out;
  // Valid scenes: by name order, at least two scenes before and two after.
  const int n = static_cast<int>(log.scenes().size());
  auto valid_scene = [&](int s) { return s >= 2 && s + 1 < n - 1; };
  // One scenario per tagged lidar_pc; several allowed tags: the largest type name (SQL MAX).
  std::map<int, std::string> by_frame, no_goal;
  for (const TagRecord& t : log.tags()) {
    if (!allowed(filter.types, t.type)) continue;
    const ClockEntry& c = log.clock()[static_cast<size_t>(t.frame)];
    if (c.scene < 0 || !valid_scene(c.scene)) continue;
    if (!allowed(filter.tokens, c.token)) continue;
    auto& type = (filter.remove_invalid_goals && !log.scenes()[static_cast<size_t>(c.scene)].goal ? no_goal : by_frame)[t.frame];
    type = std::max(type, t.type);
  }
  if (dropped)
    for (const auto& [frame, type] : no_goal)
      dropped->push_back(log_name + ": " + log.clock()[static_cast<size_t>(frame)].token + " (" + type +
                         "): dropped, its scene's goal ego_pose is missing (remove_invalid_goals)");
  for (const auto& [frame, type] : by_frame) {
    const ClockEntry& c = log.clock()[static_cast<size_t>(frame)];
    out.push_back({log.path(), log_name, c.token, type, log.info().map_version, frame, c.timestamp_us});
  }
  return out;  // by_frame is ordered by frame, i.e. by timestamp
}

std::vector<ScenarioRef> apply_type_filters(std::vector<ScenarioRef> all, const ScenarioFilter& filter) {
  // Grouped by type (in first-seen order), each group in the builder's order.
  std::vector<std::string> order;
  std::map<std::string, std::vector<ScenarioRef>> groups;
  for (auto& r : all) {
    if (!groups.count(r.type)) order.push_back(r.type);
    groups[r.type].push_back(std::move(r));
  }
  std::vector<ScenarioRef> out;
  for (const std::string& type : order) {
    auto& g = groups[type];
    if (filter.num_scenarios_per_type && static_cast<int>(g.size()) > *filter.num_scenarios_per_type) {
      // Equisampling: every floor(len/N)-th scenario, truncated to N.
      const int want = *filter.num_scenarios_per_type;
      const size_t stride = std::max<size_t>(1, g.size() / static_cast<size_t>(std::max(want, 1)));
      std::vector<ScenarioRef> kept;
      for (size_t i = 0; i < g.size() && static_cast<int>(kept.size()) < want; i += stride) kept.push_back(g[i]);
      g = std::move(kept);
    }
    if (filter.timestamp_threshold_s) {
      std::stable_sort(g.begin(), g.end(), [](const ScenarioRef& a, const ScenarioRef& b) { return a.timestamp_us < b.timestamp_us; });
      std::vector<ScenarioRef> kept;
      const auto threshold = static_cast<std::int64_t>(*filter.timestamp_threshold_s * 1e6);
      for (auto& r : g)
        if (kept.empty() || r.timestamp_us - kept.back().timestamp_us >= threshold) kept.push_back(r);
      g = std::move(kept);
    }
    for (auto& r : g) out.push_back(std::move(r));
  }
  return out;
}

scene::Scenario load_scenario(const LogReader& log, const ScenarioRef& ref) {
  const auto& clock = log.clock();
  const std::int64_t start = ref.timestamp_us + static_cast<std::int64_t>(kScenarioOffsetS * 1e6);
  const std::int64_t stop = start + static_cast<std::int64_t>(kScenarioDurationS * 1e6);
  // Every 2nd lidar_pc with timestamp in [start, stop], both ends inclusive.
  const auto first = std::lower_bound(clock.begin(), clock.end(), start,
                                      [](const ClockEntry& c, std::int64_t t) { return c.timestamp_us < t; });
  const auto last = std::upper_bound(clock.begin(), clock.end(), stop,
                                     [](std::int64_t t, const ClockEntry& c) { return t < c.timestamp_us; });
  const int i0 = static_cast<int>(first - clock.begin());
  const int i1 = static_cast<int>(last - clock.begin());
  if (i1 - i0 < 2 * kDbStepsPerIteration)
    throw DataError(log.path() + ": scenario " + ref.token + " has fewer than 2 iterations in its window");
  scene::Scenario s;
  s.token = ref.token;
  s.type = ref.type;
  s.log_name = ref.log_name;
  s.map_location = log.info().map_version;
  s.frames = log.read_frames(i0, i1, kDbStepsPerIteration);
  const int last_index = i0 + kDbStepsPerIteration * (static_cast<int>(s.frames.size()) - 1);
  const int h0 = std::max(i0 - kDbStepsPerIteration * kHistorySamples, i0 % kDbStepsPerIteration);
  s.history = log.read_frames(h0, i0, kDbStepsPerIteration);
  const int f0 = last_index + kDbStepsPerIteration;
  const int f1 = std::min(static_cast<int>(clock.size()), f0 + kDbStepsPerIteration * kFutureSamples);
  if (f0 < f1) s.future = log.read_frames(f0, f1, kDbStepsPerIteration);
  // Route and goal from the scene of iteration 0.
  const int scene_index = clock[static_cast<size_t>(i0)].scene >= 0 ? clock[static_cast<size_t>(i0)].scene
                                                                      : clock[static_cast<size_t>(ref.frame)].scene;
  if (scene_index >= 0) {
    const SceneRecord& sc = log.scenes()[static_cast<size_t>(scene_index)];
    s.route_roadblock_ids = sc.roadblock_ids;
    s.mission_goal = sc.goal;
  }
  if (s.route_roadblock_ids.empty()) throw DataError(log.path() + ": scenario " + ref.token + ": the scene's route (roadblock_ids) is empty");
  return s;
}

Dataset open_dataset(const std::string& root) {
  namespace fs = std::filesystem;
  if (!fs::is_directory(root)) throw DataError(root + ": no such directory");
  Dataset d;
  d.root = root;
  d.maps_root = root + "/maps";
  if (!fs::is_regular_file(d.maps_root + "/nuplan-maps-v1.0.json"))
    throw DataError(root + ": no maps/nuplan-maps-v1.0.json (a dataset holds maps/ and data/)");
  for (const char* sub : {"data", "nuplan-v1.1/splits"}) {
    const fs::path dir = fs::path(root) / sub;
    if (!fs::is_directory(dir)) continue;
    for (const auto& e : fs::recursive_directory_iterator(dir))
      if (e.is_regular_file() && e.path().extension() == ".db") d.logs.push_back(e.path().string());
  }
  std::sort(d.logs.begin(), d.logs.end());
  if (d.logs.empty()) throw DataError(root + ": no .db logs under data/");
  return d;
}

std::vector<ScenarioRef> find_scenarios(const Dataset& dataset, const ScenarioFilter& filter, std::vector<std::string>* unreadable,
                                        std::vector<std::string>* dropped) {
  std::vector<ScenarioRef> all;
  for (const std::string& path : dataset.logs) {
    if (!filter.log_names.empty() &&
        std::find(filter.log_names.begin(), filter.log_names.end(), std::filesystem::path(path).stem().string()) == filter.log_names.end())
      continue;
    try {
      LogReader log(path);
      auto refs = tagged_scenarios(log, filter, dropped);
      all.insert(all.end(), refs.begin(), refs.end());
    } catch (const std::exception& e) {
      if (!unreadable) throw;
      unreadable->push_back(e.what());
    }
  }
  // One token, one scenario: which copy would win would depend on the directory order.
  std::map<std::string, const ScenarioRef*> seen;
  for (const ScenarioRef& r : all)
    if (const auto [it, fresh] = seen.emplace(r.token, &r); !fresh)
      throw DataError("scenario token " + r.token + " is in two logs, " + it->second->db_path + " and " + r.db_path +
                      " (a log copied under a second name?)");
  return apply_type_filters(std::move(all), filter);
}

scene::Scenario load_scenario_by_token(const Dataset& dataset, const std::string& root, const std::string& token) {
  ScenarioFilter f;
  f.tokens = {token};
  f.remove_invalid_goals = false;
  const auto refs = find_scenarios(dataset, f);
  if (refs.empty()) throw std::invalid_argument(root + ": no scenario with token " + token);
  const LogReader log(refs.front().db_path);
  return load_scenario(log, refs.front());
}

}  // namespace hoplan::nuplan
