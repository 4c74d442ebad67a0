#include "tests/support/gl_fixture.h"

namespace hoplan::testing {

namespace {
std::string open_error;
std::shared_ptr<gl::Runtime>& runtime_slot() {
  static std::shared_ptr<gl::Runtime> runtime = []() -> std::shared_ptr<gl::Runtime> {
    try {
      auto rt = std::make_shared<gl::Runtime>(gl::ContextOptions::from_environment());
      const auto& i = rt->info();
      std::printf("[ GL       ] %s: %s, %s\n", gl::to_string(i.path), i.renderer.c_str(), i.version.c_str());
      return rt;
    } catch (const std::exception& e) {
      open_error = e.what();
      return nullptr;
    }
  }();
  return runtime;
}
}  // namespace

gl::Runtime* shared_runtime(std::string* reason) {
  gl::Runtime* rt = runtime_slot().get();
  if (reason) *reason = open_error;
  return rt;
}

ops::ComputeDevice shared_gl_device() { return ops::ComputeDevice::on(runtime_slot()); }

}  // namespace hoplan::testing
