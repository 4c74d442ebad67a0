#pragma once
// Synthetic scenario suites in nuPlan's own format: one .db log per scenario under
// data/, the town's map.gpkg under maps/, loaded back by the nuPlan reader.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "host/nuplan/log_io.h"
#include "host/scene/map.h"
#include "host/synth/scenario_types.h"
#include "host/synth/stats.h"
#include "host/synth/town.h"

namespace hoplan::synth {

inline constexpr double kLogDurationS = 40.0;  // 16 scenes of 2.5 s
inline constexpr int kFramesPerScene = 50;
// The tag is searched where the devkit finds a valid scene, the whole 15 s window and
// the 2 s history fit, and 8 s of expert future remain: [6 s, 20 s].
inline constexpr double kTagSearchBeginS = 6.0;
inline constexpr double kTagSearchEndS = 20.0;

struct GeneratedLog {
  nuplan::LogContent content;
  std::string name;
  int attempts = 0;
  SimulatedWorld::Decisions decisions;  // what the expert decided over the 40 s
  int agent_contacts = 0;
};

inline constexpr int kMaxDraws = 24;

// One scenario's log: plans the type's world, simulates 40 s, tags the first frame in
// the search window where the trigger holds; retries other draws (up to kMaxDraws) when
// the trigger is not met or the expert touches anything. Throws if no draw works.
GeneratedLog generate_log(const Town& town, const scene::Map& map, const std::string& type, int index, std::uint64_t seed,
                          const TrafficParams& traffic = {});

struct SuiteOptions {
  std::vector<std::string> types;  // empty: the 14 Val14 types
  int per_type = 1;
  std::uint64_t seed = 0;        // scenario seed
  std::uint64_t town_seed = 1;   // the first town; towns are town_seed, town_seed + 1, ...
  int towns = 1;                 // scenarios are dealt out over the towns in turn
  TrafficParams traffic;
  std::string out_dir;
  int threads = 0;  // 0: hardware concurrency
  bool overwrite = false;
  std::function<void(int done, int total)> progress;
};

struct SuiteSummary {
  int logs = 0;
  std::vector<std::string> map_paths;
  std::vector<std::string> log_paths;
  std::vector<TownStats> towns;  // measured (see stats.h)
  std::vector<LogStats> stats;   // one per log, in job order
};

// Writes the suite into out_dir atomically (a sibling temporary directory renamed at
// the end): a failure leaves no partial output. The same options give identical bytes.
SuiteSummary generate_suite(const SuiteOptions& options);

}  // namespace hoplan::synth
