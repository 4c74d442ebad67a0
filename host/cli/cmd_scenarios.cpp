// hoplan scenarios: what a nuPlan-format dataset holds.
#include <cstdio>
#include <iostream>
#include <map>
#include <set>

#include "host/cli/commands.h"
#include "host/nuplan/map_io.h"
#include "host/nuplan/scenarios.h"

namespace hoplan::cli {
namespace {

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

void add_scenarios(CLI::App& app) {
  auto* cmd = app.add_subcommand("scenarios", "List the scenarios, types, logs and maps of a nuPlan-format dataset");
  auto a = std::make_shared<ScenariosArgs>();
  cmd->add_option("dir", a->dir, "Dataset directory (maps/ and data/)")->required();
  cmd->add_option("--types", a->types, "Only these types")->delimiter(',');
  cmd->add_flag("--all-tags", a->all_tags, "Every tagged type, not only the 14 challenge types");
  cmd->callback([a] { run_scenarios(*a); });
}

}  // namespace hoplan::cli
