// hoplan synth: a synthetic scenario suite in nuPlan's format.
// hoplan scenarios: what a nuPlan-format dataset holds.
#include <chrono>
#include <iostream>
#include <map>
#include <set>

#include "host/cli/commands.h"
#include "host/cli/progress.h"
#include "host/nuplan/map_io.h"
#include "host/nuplan/scenarios.h"
#include "host/synth/suite.h"

namespace hoplan::cli {
namespace {

struct SynthArgs {
  std::vector<std::string> types{"all"};
  int per_type = 1;
  std::uint64_t seed = 0;
  std::uint64_t town_seed = 1;
  int towns = 1;
  double density = 1.0;
  double obstructions = synth::TrafficParams{}.obstructions;
  std::string out;
  int threads = 0;
  bool overwrite = false;
  bool stats = false;
};

void run_synth(const SynthArgs& a) {
  synth::SuiteOptions o;
  if (!(a.types.size() == 1 && a.types[0] == "all")) o.types = a.types;
  o.per_type = a.per_type;
  o.seed = a.seed;
  o.town_seed = a.town_seed;
  o.towns = a.towns;
  o.traffic.density = a.density;
  o.traffic.obstructions = a.obstructions;
  o.out_dir = a.out;
  o.threads = a.threads;
  o.overwrite = a.overwrite;
  ProgressBar bar("scenarios");
  o.progress = [&](int d, int t) { bar.update(d, t); };
  const auto t0 = std::chrono::steady_clock::now();
  const synth::SuiteSummary s = synth::generate_suite(o);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::cout << "wrote " << s.logs << " logs under " << a.out << "/data and " << s.map_paths.size() << " town map(s) under " << a.out << "/maps\n"
            << "  " << secs << " s (" << 60.0 * s.logs / secs << " scenarios per minute)\n";
  if (a.stats) std::cout << synth::format_stats(s.towns, s.stats);
}

struct ScenariosArgs {
  std::string dir;
  std::vector<std::string> types;
  bool all_tags = false;
};

void run_scenarios(const ScenariosArgs& a) {
  const nuplan::Dataset d = nuplan::open_dataset(a.dir);
  nuplan::ScenarioFilter filter = a.all_tags ? nuplan::ScenarioFilter{} : nuplan::ScenarioFilter::challenge();
  if (!a.types.empty()) filter.types = a.types;
  const auto refs = nuplan::find_scenarios(d, filter);
  std::map<std::string, int> per_type;
  std::set<std::string> maps;
  for (const auto& r : refs) per_type[r.type]++, maps.insert(r.map_name);
  std::cout << a.dir << ": " << d.logs.size() << " logs, " << refs.size() << " scenarios (" << (a.all_tags ? "all tags" : "challenge filter")
            << ")\n";
  for (const auto& [t, n] : per_type) std::printf("  %-58s %4d\n", t.c_str(), n);
  for (const auto& m : maps) {
    std::string version;
    try {
      version = nuplan::map_version(d.maps_root, m);
    } catch (const std::exception& e) {
      version = std::string("MISSING: ") + e.what();
    }
    std::cout << "map " << m << " version " << version << "\n";
  }
  std::cout << "logs:\n";
  for (const auto& l : d.logs) std::cout << "  " << l << "\n";
}

}  // namespace

void add_synth(CLI::App& app) {
  auto* cmd = app.add_subcommand("synth", "Generate synthetic nuPlan-format scenarios (logs + map) with an expert driver");
  auto a = std::make_shared<SynthArgs>();
  cmd->add_option("--types", a->types, "Scenario types, or 'all' for the 14 Val14 types")->delimiter(',');
  cmd->add_option("--per-type", a->per_type, "Scenarios per type")->check(CLI::Range(1, 1000000));
  cmd->add_option("--seed", a->seed, "Scenario seed: the same seeds give byte-identical files")->check(seed_validator());
  cmd->add_option("--town-seed", a->town_seed, "First town: towns are town-seed, town-seed + 1, ... (hold out towns by seed)")
      ->check(seed_validator());
  cmd->add_option("--towns", a->towns, "Number of procedural towns the scenarios are dealt over")->check(CLI::Range(1, 10000));
  cmd->add_option("--density", a->density, "Traffic density (1: about one vehicle per 24 m of lane)")->check(CLI::Range(0.05, 4.0));
  cmd->add_option("--obstructions", a->obstructions, "Double-parked cars and work zones per km of the ego route's kerb lanes")
      ->check(CLI::Range(0.0, 20.0));
  cmd->add_option("--out", a->out, "Output directory (data/ and maps/ in nuPlan's layout)")->required();
  cmd->add_option("--threads", a->threads, "Worker threads (0: all cores)")->check(CLI::Range(0, 1024));
  cmd->add_flag("--overwrite", a->overwrite, "Replace an existing output directory");
  cmd->add_flag("--stats", a->stats, "Print what the suite holds: towns, agents in view, the expert's signals and decisions");
  cmd->callback([a] { run_synth(*a); });
}

void add_scenarios(CLI::App& app) {
  auto* cmd = app.add_subcommand("scenarios", "List the scenarios, types, logs and maps of a nuPlan-format dataset");
  auto a = std::make_shared<ScenariosArgs>();
  cmd->add_option("dir", a->dir, "Dataset directory (maps/ and data/)")->required();
  cmd->add_option("--types", a->types, "Only these types")->delimiter(',');
  cmd->add_flag("--all-tags", a->all_tags, "Every tagged type, not only the 14 challenge types");
  cmd->callback([a] { run_scenarios(*a); });
}

}  // namespace hoplan::cli
