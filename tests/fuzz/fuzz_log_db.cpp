// libFuzzer target: a nuPlan .db log: opened, its scenarios found, the first two loaded
// (frames, history, future).
#include <exception>

#include "host/nuplan/log_io.h"
#include "host/nuplan/scenarios.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const hoplan::nuplan::LogReader log(hoplan::fuzz::input_file(data, size, ".db"));
    hoplan::nuplan::ScenarioFilter all;
    const auto refs = hoplan::nuplan::tagged_scenarios(log, all);
    for (std::size_t i = 0; i < refs.size() && i < 2; ++i) {
      try {
        (void)hoplan::nuplan::load_scenario(log, refs[i]);
      } catch (const std::exception&) {
      }
    }
  } catch (const std::exception&) {
  }
  return 0;
}
