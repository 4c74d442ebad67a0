// libFuzzer target: the command line's argument parsing. The input is split into
// arguments at NUL bytes; every subcommand is registered as hoplan registers it, and the
// top level's parse-complete callback (run after every option is parsed, validated and
// assigned, before any subcommand's work) throws, so no command runs. (Replacing the
// subcommands' callbacks instead would free the state their options write into.)
#include <CLI/CLI.hpp>
#include <string>
#include <vector>

#include "host/cli/commands.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::vector<std::string> args{"hoplan"};
  std::string current;
  for (std::size_t i = 0; i < size; ++i) {
    if (data[i] == 0) {
      args.push_back(current);
      current.clear();
    } else {
      current.push_back(static_cast<char>(data[i]));
    }
  }
  if (!current.empty()) args.push_back(current);
  if (args.size() > 64) return 0;
  CLI::App app{"hoplan"};
  app.require_subcommand(1);
  hoplan::cli::add_all(app);
  struct Parsed {
    bool done = true;  // a member: an empty struct inside extern "C" draws clang's -Wextern-c-compat
  };
  app.parse_complete_callback([] { throw Parsed{}; });
  std::vector<const char*> argv;
  for (const auto& a : args) argv.push_back(a.c_str());
  try {
    app.parse(static_cast<int>(argv.size()), argv.data());
  } catch (const Parsed&) {
  } catch (const CLI::Error&) {
  } catch (const std::exception&) {
  }
  return 0;
}
