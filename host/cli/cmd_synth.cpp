// hoplan synth: a synthetic scenario suite in nuPlan's format.
#include <chrono>
#include <iostream>
#include <string>

#include "host/cli/commands.h"
#include "host/cli/progress.h"
#include "host/synth/suite.h"

namespace hoplan::cli {
namespace {

struct SynthArgs {
  std::vector<std::string> types{"all"};
  int per_type = 1;
  std::uint64_t seed = 0;
  std::uint64_t town_seed = 1;
  int towns = 1;
  std::string layout = "devkit";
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
  o.layout = synth::map_layout_from_name(a.layout);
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
  std::cout << "wrote " << s.logs << " logs under " << a.out << "/data and " << s.map_paths.size() << " map(s) under " << a.out << "/maps ("
            << (o.layout == synth::MapLayout::Devkit ? std::to_string(a.towns) + " town(s) side by side in us-nv-las-vegas-strip, nuplan-devkit's layout"
                                                     : "one per town")
            << ")\n"
            << "  " << secs << " s (" << 60.0 * s.logs / secs << " scenarios per minute)\n";
  if (a.stats) std::cout << synth::format_stats(s.towns, s.stats);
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
  cmd->add_option("--layout", a->layout,
                  "Maps: devkit (default; the towns side by side in nuplan-devkit's us-nv-las-vegas-strip map, its "
                  "other three locations present, so an unmodified devkit loads the dataset) or towns (one map per town)")
      ->check(CLI::IsMember({"devkit", "towns"}));
  cmd->add_option("--density", a->density, "Traffic density (1: about one vehicle per 24 m of lane)")->check(CLI::Range(0.05, 4.0));
  cmd->add_option("--obstructions", a->obstructions, "Double-parked cars and work zones per km of the ego route's kerb lanes")
      ->check(CLI::Range(0.0, 20.0));
  cmd->add_option("--out", a->out, "Output directory (data/ and maps/ in nuPlan's layout)")->required();
  cmd->add_option("--threads", a->threads, "Worker threads (0: all cores)")->check(CLI::Range(0, 1024));
  cmd->add_flag("--overwrite", a->overwrite, "Replace an existing output directory");
  cmd->add_flag("--stats", a->stats, "Print what the suite holds: towns, agents in view, the expert's signals and decisions");
  cmd->callback([a] { run_synth(*a); });
}

}  // namespace hoplan::cli
