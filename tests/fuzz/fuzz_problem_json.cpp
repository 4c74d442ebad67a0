// libFuzzer target: hoplan solve's problem JSON, parsed and validated (not solved: the
// solver's own input checks are what a bad file meets first).
#include <exception>
#include <nlohmann/json.hpp>

#include "host/solver/post_solver.h"
#include "host/solver/problem_json.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const nlohmann::json j = nlohmann::json::parse(data, data + size, nullptr, false);
  if (j.is_discarded()) return 0;
  try {
    const auto file = hoplan::solver::parse_problem(j, "fuzz.json");
    (void)hoplan::solver::validate(file.problem);
  } catch (const std::exception&) {
  }
  return 0;
}
