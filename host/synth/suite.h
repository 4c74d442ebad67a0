#pragma once
// Synthetic scenario suites in nuPlan's own format: one .db log per scenario under
// data/, the towns' maps under maps/ (see MapLayout), loaded back by the nuPlan reader
// and by nuplan-devkit.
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

// Agents that yield at junctions make queues: a right turn behind a busy stop-controlled
// junction took 39 draws in judge10's towns (most take 1-5).
inline constexpr int kMaxDraws = 64;

// One scenario's log: plans the type's world, simulates 40 s, tags the first frame in
// the search window where the trigger holds; retries other draws (up to kMaxDraws) when
// the trigger is not met or the expert touches anything. Throws if no draw works.
GeneratedLog generate_log(const Town& town, const scene::Map& map, const std::string& type, int index, std::uint64_t seed,
                          const TrafficParams& traffic = {});

// How the towns' maps are laid out under maps/.
enum class MapLayout {
  // What an unmodified nuplan-devkit loads: its four map locations, each with a map; the
  // suite's towns side by side (make_town's slots) in the us-nv-las-vegas-strip map, the
  // other three locations valid maps without features. Logs name us-nv-las-vegas-strip.
  Devkit,
  // One map per town, named hoplan-synth-town-<seed>, each town where it lies alone.
  Towns,
};
MapLayout map_layout_from_name(const std::string& name);  // "devkit" | "towns"
// nuplan-devkit's map locations (GPKGMapsDB's MAP_LOCATIONS) with the map version each
// is written under and its UTM zone.
struct DevkitLocation {
  const char* name;
  const char* version;
  int utm_epsg;
};
inline constexpr DevkitLocation kDevkitLocations[] = {
    {"us-nv-las-vegas-strip", "9.15.1915", 32611},
    {"us-ma-boston", "9.12.1817", 32619},
    {"us-pa-pittsburgh-hazelwood", "9.17.1937", 32617},
    {"sg-one-north", "9.17.1964", 32648},
};
inline constexpr const char* kDevkitTownsLocation = "us-nv-las-vegas-strip";

struct SuiteOptions {
  std::vector<std::string> types;  // empty: the 14 Val14 types
  MapLayout layout = MapLayout::Devkit;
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
