#include "bench/gl_bench.h"

#include <string>

namespace hoplan::bench {

std::shared_ptr<gl::Runtime> gl_runtime(benchmark::State& state) {
  static std::string error;
  static std::shared_ptr<gl::Runtime> rt = []() -> std::shared_ptr<gl::Runtime> {
    try {
      return std::make_shared<gl::Runtime>(gl::ContextOptions::from_environment());
    } catch (const std::exception& e) {
      error = e.what();
      return nullptr;
    }
  }();
  if (!rt) state.SkipWithError(("no GL context: " + error).c_str());
  return rt;
}

}  // namespace hoplan::bench
