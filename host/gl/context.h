#pragma once
// A headless OpenGL >= 4.3 core context for compute, with no display.
//
// Paths, tried in this order unless one is forced:
//   egl-device       EGL_EXT_device_enumeration + EGL_EXT_platform_device: how NVIDIA
//                    runs headless; Mesa also lists its software device here.
//   egl-surfaceless  EGL_MESA_platform_surfaceless: Mesa (llvmpipe, or a Mesa GPU driver).
//   osmesa           libOSMesa (Mesa <= 25.0): a legacy software fallback.
// The device: `gpu` accepts only hardware renderers, `cpu` only software ones
// (llvmpipe, softpipe), `auto` prefers hardware and takes software otherwise.
// Forced by --gl / --gl-device on the command line or HOPLAN_GL / HOPLAN_GL_DEVICE.
#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace hoplan::gl {

enum class Path { Auto, EglDevice, EglSurfaceless, OSMesa };
enum class DeviceKind { Auto, Cpu, Gpu };

const char* to_string(Path p);
const char* to_string(DeviceKind d);
// Parse "egl-device" etc.; throws std::invalid_argument naming the accepted values.
Path parse_path(const std::string& s);
DeviceKind parse_device(const std::string& s);

struct ContextOptions {
  Path path = Path::Auto;
  DeviceKind device = DeviceKind::Auto;
  // Options not set explicitly are taken from HOPLAN_GL and HOPLAN_GL_DEVICE.
  static ContextOptions from_environment();
};

// Limits the kernels depend on: queried, never assumed.
struct Limits {
  std::int64_t max_ssbo_size = 0;           // GL_MAX_SHADER_STORAGE_BLOCK_SIZE, bytes
  int ssbo_offset_alignment = 0;            // GL_SHADER_STORAGE_BUFFER_OFFSET_ALIGNMENT
  int max_ssbo_bindings = 0;                // GL_MAX_SHADER_STORAGE_BUFFER_BINDINGS
  int max_compute_ssbo_blocks = 0;          // GL_MAX_COMPUTE_SHADER_STORAGE_BLOCKS
  int max_shared_memory = 0;                // GL_MAX_COMPUTE_SHARED_MEMORY_SIZE, bytes
  int max_workgroup_size[3] = {0, 0, 0};    // GL_MAX_COMPUTE_WORK_GROUP_SIZE
  int max_workgroup_count[3] = {0, 0, 0};   // GL_MAX_COMPUTE_WORK_GROUP_COUNT
  int max_workgroup_invocations = 0;        // GL_MAX_COMPUTE_WORK_GROUP_INVOCATIONS
  int timer_bits = 0;                       // GL_QUERY_COUNTER_BITS of GL_TIMESTAMP (0: no timer)
  int subgroup_size = 0;                    // GL_SUBGROUP_SIZE_KHR, 0 if KHR_shader_subgroup absent
};

struct ContextInfo {
  Path path = Path::Auto;
  std::string platform_detail;  // e.g. "EGL 1.5 device 1 of 2 (EGL_MESA_device_software)"
  std::string vendor, renderer, version, glsl_version;
  int major = 0, minor = 0;
  bool software = false;        // llvmpipe / softpipe / SwiftShader
  Limits limits;
  std::vector<std::string> extensions;
  bool has_extension(const std::string& name) const;
};

// Thrown when no path opens; what() lists every attempt and its exact reason.
class Unavailable : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Context {
 public:
  // Opens the first path that works; `attempts` (optional) receives one line per try.
  static std::unique_ptr<Context> open(const ContextOptions& options,
                                       std::vector<std::string>* attempts = nullptr);
  virtual ~Context();
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  const ContextInfo& info() const { return info_; }
  // Makes this context current on the calling thread and installs its GL table.
  void make_current();
  // The context made current last (nullptr if none or destroyed).
  static Context* current();

 protected:
  Context() = default;
  virtual void bind_platform() = 0;   // platform MakeCurrent
  virtual void reload_api() = 0;      // fill api() through this platform
  virtual void release_platform() {}  // platform "make nothing current"
  void mark_current();
  ContextInfo info_;
};

}  // namespace hoplan::gl
