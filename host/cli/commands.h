#pragma once
#include <stdexcept>
// Subcommands of the `hoplan` command line: thin layers over the library.
#include <CLI/CLI.hpp>
#include <string>

#include "host/gl/context.h"

namespace hoplan::cli {

// A command that finished its work but some of it failed (a scenario that could not be
// simulated or written, a log that could not be read): hoplan prints it and exits 2.
struct PartialFailure : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// A seed: digits only (CLI11's NonNegativeNumber would let "-1" wrap into a uint64 and
// print its range as a 309-digit number).
inline CLI::Validator seed_validator() {
  return CLI::Validator(
      [](std::string& s) {
        if (s.empty() || s.size() > 19 || s.find_first_not_of("0123456789") != std::string::npos)
          return "a seed is a whole number from 0 to 9999999999999999999, got '" + s + "'";
        return std::string();
      },
      "SEED");
}


// --gl and --gl-device (which GL context), defaulting to HOPLAN_GL / HOPLAN_GL_DEVICE.
// Where the kernels run is each command's --backend (ops/device.h).
struct GlFlags {
  std::string path;
  std::string device;
  void add_to(CLI::App& app);
  gl::ContextOptions options() const;  // throws std::invalid_argument on bad values
};

void add_info(CLI::App& app);
void add_demo(CLI::App& app);
void add_solve(CLI::App& app);
void add_infer(CLI::App& app);
void add_plan(CLI::App& app);
void add_synth(CLI::App& app);
void add_scenarios(CLI::App& app);
void add_render(CLI::App& app);
void add_simulate(CLI::App& app);
void add_merge(CLI::App& app);
void add_report(CLI::App& app);
void add_cache(CLI::App& app);
// All of the above, in hoplan's order (main and the CLI fuzz target).
void add_all(CLI::App& app);

}  // namespace hoplan::cli
