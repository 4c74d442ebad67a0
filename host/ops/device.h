#pragma once
// Where the kernels run. The op API the pipeline calls takes a ComputeDevice and picks
// the reference CPU kernel (kernels/) or the GLSL shader (shaders/) for it.
//
//   --backend cpu   reference C++ kernels, no GL at all
//   --backend gl    GLSL compute shaders in the context chosen by --gl / --gl-device
//   --backend auto  gl when that context is on a hardware GPU, else cpu (on a machine
//                   without a GPU the CPU kernels beat llvmpipe by far)
// so `--gl-device gpu` gives the GPU pipeline, `--gl-device cpu` the CPU one, and
// `--gl-device cpu --backend gl` runs the shaders on llvmpipe (equivalence checks).
// One word, one meaning: --backend is where kernels run, --gl-device which GL context.
#include <memory>
#include <string>

#include "host/gl/runtime.h"

namespace hoplan::ops {

enum class Backend { Auto, Cpu, Gl };
const char* to_string(Backend b);
Backend parse_backend(const std::string& s);  // throws std::invalid_argument

class ComputeDevice {
 public:
  // CPU only.
  ComputeDevice() = default;
  // Resolves `backend`; for auto, a GL failure is reported once through `note` (the
  // reason) and the CPU is used. For gl, a failure throws gl::Unavailable.
  static ComputeDevice open(Backend backend, const gl::ContextOptions& options, std::string* note = nullptr);

  // Runs on an existing runtime (shared by many ops and planners).
  static ComputeDevice on(std::shared_ptr<gl::Runtime> runtime);

  bool uses_gl() const { return runtime_ != nullptr; }
  gl::Runtime& runtime() const { return *runtime_; }
  std::string describe() const;

 private:
  std::shared_ptr<gl::Runtime> runtime_;
};

}  // namespace hoplan::ops
