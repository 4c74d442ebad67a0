// hoplan merge: the tables of several runs (shards) as one run would give them.
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "host/cli/commands.h"
#include "host/eval/runner.h"

namespace hoplan::cli {
namespace {

struct MergeArgs {
  std::vector<std::string> runs;
  std::string out;
};

}  // namespace

void add_merge(CLI::App& app) {
  auto* merge = app.add_subcommand("merge", "Aggregate the scenario results of several runs (shards) into one set of tables");
  auto m = std::make_shared<MergeArgs>();
  merge->add_option("runs", m->runs, "Run directories")->required();
  merge->add_option("--out", m->out, "Where to write the tables (default: the first run)");
  merge->callback([m] { std::cout << eval::write_tables(m->runs, m->out.empty() ? m->runs.front() : m->out); });
}

}  // namespace hoplan::cli
