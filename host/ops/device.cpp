#include "host/ops/device.h"

#include <stdexcept>

namespace hoplan::ops {

const char* to_string(Backend b) {
  switch (b) {
    case Backend::Auto: return "auto";
    case Backend::Cpu: return "cpu";
    case Backend::Gl: return "gl";
  }
  return "?";
}

Backend parse_backend(const std::string& s) {
  for (Backend b : {Backend::Auto, Backend::Cpu, Backend::Gl}) {
    if (s == to_string(b)) return b;
  }
  throw std::invalid_argument("backend '" + s + "' is not one of auto, cpu, gl");
}

ComputeDevice ComputeDevice::open(Backend backend, const gl::ContextOptions& options, std::string* note) {
  ComputeDevice d;
  if (backend == Backend::Cpu) return d;
  if (backend == Backend::Gl) {
    d.runtime_ = std::make_shared<gl::Runtime>(options);
    return d;
  }
  if (options.device == gl::DeviceKind::Cpu) {
    if (note) *note = "--gl-device cpu: running the reference CPU kernels";
    return d;
  }
  try {
    auto rt = std::make_shared<gl::Runtime>(options);
    if (rt->info().software) {
      if (note) *note = "GL opened only the software renderer " + rt->info().renderer + "; using the CPU kernels";
      return d;
    }
    d.runtime_ = std::move(rt);
  } catch (const gl::Unavailable& e) {
    if (note) *note = std::string(e.what()) + "\nusing the CPU kernels";
  }
  return d;
}

ComputeDevice ComputeDevice::on(std::shared_ptr<gl::Runtime> runtime) {
  ComputeDevice d;
  d.runtime_ = std::move(runtime);
  return d;
}

std::string ComputeDevice::describe() const {
  if (!runtime_) return "cpu (reference kernels)";
  const auto& i = runtime_->info();
  return std::string("gl (") + gl::to_string(i.path) + ", " + i.renderer + ")";
}

}  // namespace hoplan::ops
