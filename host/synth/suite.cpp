#include "host/synth/suite.h"

#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>
#include <stdexcept>
#include <thread>

#include "host/nuplan/map_io.h"
#include "host/scene/vehicle.h"
#include "host/synth/expert_check.h"
#include "host/synth/scenario_types.h"

namespace hoplan::synth {

namespace fs = std::filesystem;

namespace {

std::uint64_t mix(std::uint64_t a, std::uint64_t b) {
  std::uint64_t z = a * 0x9E3779B97F4A7C15ull + b + 0x632BE59BD9B4E019ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

int type_index(const std::string& type) {
  const auto& all = scene::val14_scenario_types();
  const auto it = std::find(all.begin(), all.end(), type);
  if (it == all.end()) throw std::invalid_argument("synth: unknown scenario type '" + type + "'");
  return static_cast<int>(it - all.begin());
}

}  // namespace

GeneratedLog generate_log(const Town& town, const scene::Map& map, const std::string& type, int index, std::uint64_t seed,
                          const TrafficParams& traffic) {
  const int ti = type_index(type);
  std::string last_reason;
  std::vector<scene::MapId> route;
  const bool debug = std::getenv("HOPLAN_DEBUG_DRAWS") != nullptr;
  for (int attempt = 0; attempt < kMaxDraws; ++attempt) {
    if (debug && attempt > 0)
      std::fprintf(stderr, "draw %d of '%s' #%d in town %llu given up: %s\n", attempt, type.c_str(), index, static_cast<unsigned long long>(town.seed),
                   last_reason.c_str());
    const std::uint64_t log_seed =
        mix(mix(mix(seed, town.seed), static_cast<std::uint64_t>(ti)), static_cast<std::uint64_t>(index) * 64 + static_cast<std::uint64_t>(attempt));
    std::mt19937_64 rng(log_seed);
    TokenSource tokens(log_seed ^ 0x5bd1e995ull);
    SimulatedWorld world;
    // The tag is searched while the world runs: a draw whose trigger has not come by the
    // end of the search window (or whose expert touched something) is given up there.
    // trigger_holds at k reads at most kTriggerLookahead frames after k, so each k is
    // tested once enough frames exist and the tag is the one the whole log would give.
    const int k0 = static_cast<int>(kTagSearchBeginS / kLogDt), k1 = static_cast<int>(kTagSearchEndS / kLogDt);
    int tag = -1, k_next = k0;
    size_t checked = 0;
    bool touched = false;
    const GiveUp give_up = [&](const std::vector<scene::Frame>& frames) {
      for (; checked < frames.size() && !touched; ++checked) touched = ego_touches(frames[checked]);
      for (; tag < 0 && k_next <= k1 && k_next + kTriggerLookahead < static_cast<int>(frames.size()); ++k_next)
        if (trigger_holds(type, map, frames, k_next)) tag = k_next;
      return touched || (tag < 0 && k_next > k1);
    };
    try {
      ScenarioPlan plan = plan_scenario(town, map, type, rng, tokens, traffic);
      plan.world.duration_s = kLogDurationS;
      world = simulate(town, map, plan.world, give_up);
      route = plan.route_roadblocks;
    } catch (const std::invalid_argument& e) {
      last_reason = e.what();
      continue;
    }
    give_up(world.frames);  // the last second
    if (touched) {
      last_reason = "the expert touched another object";
      continue;
    }
    if (tag < 0) {
      last_reason = "the trigger did not happen between 6 s and 20 s";
      continue;
    }
    if (const ExpertReport rep = check_expert(map, world.frames); !rep.clean()) {
      last_reason = rep.collisions ? "the expert touched another object" : "the expert's log is not clean: " + rep.summary();
      continue;
    }
    GeneratedLog out;
    out.attempts = attempt + 1;
    out.decisions = world.expert;
    out.agent_contacts = world.agent_contacts;
    char name[96];
    std::snprintf(name, sizeof name, "2021.10.%02d.12.00.00_veh-77_%05d_%05d_t%llu", 1 + ti % 28, ti * 1000 + index,
                  static_cast<int>(seed % 100000), static_cast<unsigned long long>(town.seed));
    out.name = name;
    nuplan::LogContent& log = out.content;
    log.info = {tokens.next(), "veh-77", "2021-10-01", 0, name, "synthetic", town.map.location};
    const std::int64_t base = 1633089600000000LL + static_cast<std::int64_t>(ti * 1000 + index) * 3'600'000'000LL;
    log.info.timestamp_us = base;
    log.frames = std::move(world.frames);
    for (auto& f : log.frames) {
      f.timestamp_us += base;
      f.ego.timestamp_us = f.timestamp_us;
      f.token = tokens.next();
    }
    const int n = static_cast<int>(log.frames.size());
    for (int s = 0; s * kFramesPerScene < n; ++s) {
      char scene_name[32];
      std::snprintf(scene_name, sizeof scene_name, "scene-%04d", s);
      log.scenes.push_back({tokens.next(), scene_name, s * kFramesPerScene, "", n - 1, route});
    }
    log.tags.push_back({tag, type, tokens.next(), ""});
    return out;
  }
  throw std::runtime_error("synth: could not generate '" + type + "' #" + std::to_string(index) + " in town " + std::to_string(town.seed) + " in " +
                           std::to_string(kMaxDraws) + " draws: " + last_reason);
}

namespace {
// What --overwrite may delete: a directory holding only data/ and maps/ (what a suite is),
// or nothing at all; a home directory or a source tree passed by mistake is not that.
bool looks_like_a_suite(const fs::path& dir) {
  if (!fs::is_directory(dir)) return false;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (!(e.is_directory() && (name == "data" || name == "maps"))) return false;
  }
  return true;
}
}  // namespace

MapLayout map_layout_from_name(const std::string& name) {
  if (name == "devkit") return MapLayout::Devkit;
  if (name == "towns") return MapLayout::Towns;
  throw std::invalid_argument("synth: --layout '" + name + "' is not one of devkit, towns");
}

namespace {
// Appends a town's map to a shared one (ids are disjoint by make_town's slots).
void append_map(scene::MapData& into, const scene::MapData& m) {
  auto add = [](auto& a, const auto& b) { a.insert(a.end(), b.begin(), b.end()); };
  add(into.lanes, m.lanes), add(into.lane_connectors, m.lane_connectors), add(into.roadblocks, m.roadblocks);
  add(into.roadblock_connectors, m.roadblock_connectors), add(into.intersections, m.intersections);
  add(into.crosswalks, m.crosswalks), add(into.walkways, m.walkways), add(into.carparks, m.carparks);
  add(into.road_segments, m.road_segments), add(into.generic_drivable, m.generic_drivable), add(into.pudo, m.pudo);
  add(into.stop_lines, m.stop_lines), add(into.boundaries, m.boundaries), add(into.traffic_lights, m.traffic_lights);
}
}  // namespace

SuiteSummary generate_suite(const SuiteOptions& opt) {
  if (opt.out_dir.empty()) throw std::invalid_argument("synth: no output directory");
  if (opt.per_type < 1) throw std::invalid_argument("synth: --per-type must be at least 1");
  const std::vector<std::string> types = opt.types.empty() ? scene::val14_scenario_types() : opt.types;
  for (const auto& t : types) type_index(t);  // unknown types fail before any work
  const fs::path out(opt.out_dir);
  if (fs::exists(out) && !opt.overwrite)
    throw std::invalid_argument(opt.out_dir + ": already exists (pass --overwrite to replace it)");
  if (fs::exists(out) && !looks_like_a_suite(out))
    throw std::invalid_argument(opt.out_dir + ": --overwrite replaces only a dataset hoplan synth wrote (data/ and maps/ and nothing else); "
                                "this directory holds other files, so it is left alone");
  fs::path tmp = out;
  tmp += ".partial-" + std::to_string(::getpid());
  fs::remove_all(tmp);
  struct Cleanup {
    fs::path p;
    bool armed = true;
    ~Cleanup() {
      if (armed) {
        std::error_code ec;
        fs::remove_all(p, ec);
      }
    }
  } cleanup{tmp};

  if (opt.towns < 1) throw std::invalid_argument("synth: --towns must be at least 1");
  const bool devkit = opt.layout == MapLayout::Devkit;
  if (devkit && opt.towns > kTownSlots)
    throw std::invalid_argument("synth: the devkit layout holds at most " + std::to_string(kTownSlots) +
                                " towns in its one map (use --layout towns for more)");
  std::vector<Town> towns;
  std::vector<std::string> town_names;  // for the statistics: the town, whatever map holds it
  std::vector<std::unique_ptr<scene::Map>> maps;
  std::vector<scene::MapData> files;  // the map files to write
  for (int i = 0; i < opt.towns; ++i) {
    towns.push_back(make_town(opt.town_seed + static_cast<std::uint64_t>(i), {}, devkit ? i : 0));
    town_names.push_back(towns.back().map.location);
    if (devkit) {  // every town in the one map its logs name
      towns.back().map.location = kDevkitLocations[0].name;
      towns.back().map.version = kDevkitLocations[0].version;
    }
    maps.push_back(std::make_unique<scene::Map>(towns.back().map));
  }
  if (devkit) {
    for (const DevkitLocation& loc : kDevkitLocations) {
      scene::MapData d;
      d.location = loc.name, d.version = loc.version, d.utm_epsg = loc.utm_epsg;
      files.push_back(std::move(d));
    }
    for (const Town& t : towns) append_map(files.front(), t.map);
  } else {
    for (const Town& t : towns) files.push_back(t.map);
  }
  nlohmann::json versions;
  for (const scene::MapData& m : files) {
    const fs::path map_dir = tmp / "maps" / m.location / m.version;
    fs::create_directories(map_dir);
    nuplan::write_map_gpkg((map_dir / "map.gpkg").string(), m);
    versions[m.location] = {{"version", m.version}, {"layers", nlohmann::json::object()}};
  }
  fs::create_directories(tmp / "data");
  std::ofstream(tmp / "maps" / "nuplan-maps-v1.0.json") << versions.dump(2) << "\n";

  struct Job {
    std::string type;
    int index;
  };
  std::vector<Job> jobs;
  for (const auto& t : types)
    for (int i = 0; i < opt.per_type; ++i) jobs.push_back({t, i});
  std::vector<std::string> names(jobs.size());
  std::vector<LogStats> stats(jobs.size());
  std::atomic<size_t> next{0};
  std::atomic<int> done{0};
  std::mutex mu;
  std::string error;
  auto worker = [&] {
    for (size_t j; (j = next++) < jobs.size();) {
      try {
        const size_t ti = j % towns.size();
        GeneratedLog g = generate_log(towns[ti], *maps[ti], jobs[j].type, jobs[j].index, opt.seed, opt.traffic);
        stats[j] = measure_log(g.content.frames, g.content.tags.front().frame, jobs[j].type);
        stats[j].town = town_names[ti], stats[j].draws = g.attempts;
        stats[j].decisions = g.decisions, stats[j].agent_contacts = g.agent_contacts;
        nuplan::write_log((tmp / "data" / (g.name + ".db")).string(), g.content);
        names[j] = g.name;
      } catch (const std::exception& e) {
        std::lock_guard lock(mu);
        if (error.empty()) error = e.what();
        next = jobs.size();
      }
      const int d = ++done;
      if (opt.progress) {
        std::lock_guard lock(mu);
        opt.progress(d, static_cast<int>(jobs.size()));
      }
    }
  };
  const int threads = std::max(1, opt.threads > 0 ? opt.threads : static_cast<int>(std::thread::hardware_concurrency()));
  std::vector<std::thread> pool;
  for (int i = 0; i < std::min<int>(threads, static_cast<int>(jobs.size())); ++i) pool.emplace_back(worker);
  for (auto& t : pool) t.join();
  if (!error.empty()) throw std::runtime_error(error);

  if (fs::exists(out)) fs::remove_all(out);
  fs::rename(tmp, out);
  cleanup.armed = false;
  SuiteSummary s;
  s.logs = static_cast<int>(jobs.size());
  s.stats = std::move(stats);
  for (size_t i = 0; i < towns.size(); ++i) {
    s.towns.push_back(measure_town(towns[i]));
    s.towns.back().location = town_names[i];  // the town, not the map it shares
  }
  for (const scene::MapData& m : files) s.map_paths.push_back((out / "maps" / m.location / m.version / "map.gpkg").string());
  for (const auto& n : names) s.log_paths.push_back((out / "data" / (n + ".db")).string());
  return s;
}

}  // namespace hoplan::synth
