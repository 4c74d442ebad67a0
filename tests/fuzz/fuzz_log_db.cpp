// libFuzzer target: a nuPlan .db log: opened, its scenarios found, the first two loaded
// (frames, history, future); then the window from the log's first lidar_pc, tagged or not,
// so that a short seed log (no scene has the two neighbours a tagged scenario needs) still
// drives load_scenario and the frame reader.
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
    if (!log.clock().empty()) {
      const auto& first = log.clock().front();
      hoplan::nuplan::ScenarioRef r;
      r.db_path = log.path();
      r.token = first.token;
      r.type = "untagged";
      r.frame = 0;
      // The window opens kScenarioOffsetS before the tag: put the tag so that it opens here.
      r.timestamp_us = first.timestamp_us - static_cast<std::int64_t>(hoplan::nuplan::kScenarioOffsetS * 1e6);
      try {
        (void)hoplan::nuplan::load_scenario(log, r);
      } catch (const std::exception&) {
      }
    }
  } catch (const std::exception&) {
  }
  return 0;
}
