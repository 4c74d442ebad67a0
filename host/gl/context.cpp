#include "host/gl/context.h"

#include <dlfcn.h>

#define EGL_NO_PLATFORM_SPECIFIC_TYPES 1
#include <EGL/egl.h>
#include <EGL/eglext.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <sstream>

#include "host/gl/gl_api.h"

namespace hoplan::gl {

// ---------------------------------------------------------------- names and options
const char* to_string(Path p) {
  switch (p) {
    case Path::Auto: return "auto";
    case Path::EglDevice: return "egl-device";
    case Path::EglSurfaceless: return "egl-surfaceless";
    case Path::OSMesa: return "osmesa";
  }
  return "?";
}

const char* to_string(DeviceKind d) {
  switch (d) {
    case DeviceKind::Auto: return "auto";
    case DeviceKind::Cpu: return "cpu";
    case DeviceKind::Gpu: return "gpu";
  }
  return "?";
}

Path parse_path(const std::string& s) {
  for (Path p : {Path::Auto, Path::EglDevice, Path::EglSurfaceless, Path::OSMesa}) {
    if (s == to_string(p)) return p;
  }
  throw std::invalid_argument("GL path '" + s + "' is not one of auto, egl-device, egl-surfaceless, osmesa");
}

DeviceKind parse_device(const std::string& s) {
  for (DeviceKind d : {DeviceKind::Auto, DeviceKind::Cpu, DeviceKind::Gpu}) {
    if (s == to_string(d)) return d;
  }
  throw std::invalid_argument("device '" + s + "' is not one of auto, cpu, gpu");
}

ContextOptions ContextOptions::from_environment() {
  ContextOptions o;
  if (const char* p = std::getenv("HOPLAN_GL"); p && *p) o.path = parse_path(p);
  if (const char* d = std::getenv("HOPLAN_GL_DEVICE"); d && *d) o.device = parse_device(d);
  return o;
}

namespace {
// The context current on this thread (a GL context is current per thread).
Context*& current_slot() {
  thread_local Context* current = nullptr;
  return current;
}
}  // namespace

Context* Context::current() { return current_slot(); }
void Context::mark_current() { current_slot() = this; }

void Context::make_current() {
  bind_platform();
  reload_api();
  mark_current();
}

Context::~Context() {
  if (current_slot() == this) {
    current_slot() = nullptr;
    api() = Api{};  // no context: GL calls through the table must not happen
  }
}

bool ContextInfo::has_extension(const std::string& name) const {
  return std::find(extensions.begin(), extensions.end(), name) != extensions.end();
}

namespace {

bool is_software_renderer(const std::string& renderer) {
  for (const char* sw : {"llvmpipe", "softpipe", "SwiftShader", "swrast"}) {
    if (renderer.find(sw) != std::string::npos) return true;
  }
  return false;
}

bool has_token(const char* list, const char* token) {
  if (!list) return false;
  const std::size_t n = std::strlen(token);
  for (const char* p = list; (p = std::strstr(p, token)); p += n) {
    const bool starts = p == list || p[-1] == ' ';
    const bool ends = p[n] == ' ' || p[n] == '\0';
    if (starts && ends) return true;
  }
  return false;
}

// Reads the context's identity and limits through the freshly loaded table.
void query_info(ContextInfo& info) {
  Api& gl = api();
  auto str = [&](GLenum e) {
    const GLubyte* s = gl.GetString(e);
    return s ? std::string(reinterpret_cast<const char*>(s)) : std::string();
  };
  info.vendor = str(GL_VENDOR);
  info.renderer = str(GL_RENDERER);
  info.version = str(GL_VERSION);
  info.glsl_version = str(GL_SHADING_LANGUAGE_VERSION);
  gl.GetIntegerv(GL_MAJOR_VERSION, &info.major);
  gl.GetIntegerv(GL_MINOR_VERSION, &info.minor);
  info.software = is_software_renderer(info.renderer);
  GLint n = 0;
  gl.GetIntegerv(GL_NUM_EXTENSIONS, &n);
  info.extensions.clear();
  for (GLint i = 0; i < n; ++i) {
    const GLubyte* e = gl.GetStringi(GL_EXTENSIONS, static_cast<GLuint>(i));
    if (e) info.extensions.emplace_back(reinterpret_cast<const char*>(e));
  }
  Limits& l = info.limits;
  GLint64 ssbo = 0;
  gl.GetInteger64v(GL_MAX_SHADER_STORAGE_BLOCK_SIZE, &ssbo);
  l.max_ssbo_size = ssbo;
  gl.GetIntegerv(GL_SHADER_STORAGE_BUFFER_OFFSET_ALIGNMENT, &l.ssbo_offset_alignment);
  gl.GetIntegerv(GL_MAX_SHADER_STORAGE_BUFFER_BINDINGS, &l.max_ssbo_bindings);
  gl.GetIntegerv(GL_MAX_COMPUTE_SHADER_STORAGE_BLOCKS, &l.max_compute_ssbo_blocks);
  gl.GetIntegerv(GL_MAX_COMPUTE_SHARED_MEMORY_SIZE, &l.max_shared_memory);
  gl.GetIntegerv(GL_MAX_COMPUTE_WORK_GROUP_INVOCATIONS, &l.max_workgroup_invocations);
  for (GLuint i = 0; i < 3; ++i) {
    gl.GetIntegeri_v(GL_MAX_COMPUTE_WORK_GROUP_SIZE, i, &l.max_workgroup_size[i]);
    gl.GetIntegeri_v(GL_MAX_COMPUTE_WORK_GROUP_COUNT, i, &l.max_workgroup_count[i]);
  }
  gl.GetQueryiv(GL_TIMESTAMP, GL_QUERY_COUNTER_BITS, &l.timer_bits);
  if (info.has_extension("GL_KHR_shader_subgroup")) {
    constexpr GLenum kSubgroupSize = 0x9532;  // GL_SUBGROUP_SIZE_KHR
    gl.GetIntegerv(kSubgroupSize, &l.subgroup_size);
  }
  gl.GetError();  // a query an old driver does not know must not poison later checks
}

// Loads the GL table and checks the version; returns an empty string or the reason.
std::string finish_open(ContextInfo& info, ProcLoader loader, void* user, DeviceKind device) {
  std::string missing;
  if (!load_api(api(), loader, user, missing)) return "GL entry points missing: " + missing;
  query_info(info);
  if (info.major < 4 || (info.major == 4 && info.minor < 3)) {
    return "context is OpenGL " + info.version + " (" + info.renderer + "); hoplan needs 4.3 core for compute";
  }
  if (device == DeviceKind::Gpu && info.software) {
    return "renderer '" + info.renderer + "' is software, but --gl-device gpu asks for a hardware GPU";
  }
  if (device == DeviceKind::Cpu && !info.software) {
    return "renderer '" + info.renderer + "' is a hardware GPU, but --gl-device cpu asks for a software renderer";
  }
  return {};
}

// ---------------------------------------------------------------- EGL
struct EglLib {
  void* handle = nullptr;
  PFNEGLGETPROCADDRESSPROC GetProcAddress = nullptr;
  PFNEGLGETERRORPROC GetError = nullptr;
  PFNEGLQUERYSTRINGPROC QueryString = nullptr;
  PFNEGLINITIALIZEPROC Initialize = nullptr;
  PFNEGLTERMINATEPROC Terminate = nullptr;
  PFNEGLBINDAPIPROC BindAPI = nullptr;
  PFNEGLCHOOSECONFIGPROC ChooseConfig = nullptr;
  PFNEGLCREATECONTEXTPROC CreateContext = nullptr;
  PFNEGLDESTROYCONTEXTPROC DestroyContext = nullptr;
  PFNEGLMAKECURRENTPROC MakeCurrent = nullptr;
  PFNEGLCREATEPBUFFERSURFACEPROC CreatePbufferSurface = nullptr;
  PFNEGLDESTROYSURFACEPROC DestroySurface = nullptr;
  PFNEGLQUERYDEVICESEXTPROC QueryDevicesEXT = nullptr;
  PFNEGLQUERYDEVICESTRINGEXTPROC QueryDeviceStringEXT = nullptr;
  PFNEGLGETPLATFORMDISPLAYEXTPROC GetPlatformDisplayEXT = nullptr;

  // The library stays loaded for the process: drivers keep state behind it.
  static EglLib* get(std::string& error) {
    static EglLib lib;
    static std::string load_error = lib.load();
    error = load_error;
    return load_error.empty() ? &lib : nullptr;
  }

 private:
  std::string load() {
    handle = dlopen("libEGL.so.1", RTLD_NOW | RTLD_GLOBAL);
    if (!handle) return std::string("cannot load libEGL.so.1 (") + dlerror() + "); install libegl1";
#define HOPLAN_EGL_SYM(name)                                                 \
  name = reinterpret_cast<decltype(name)>(dlsym(handle, "egl" #name));       \
  if (!name) return "libEGL.so.1 lacks egl" #name;
    HOPLAN_EGL_SYM(GetProcAddress)
    HOPLAN_EGL_SYM(GetError)
    HOPLAN_EGL_SYM(QueryString)
    HOPLAN_EGL_SYM(Initialize)
    HOPLAN_EGL_SYM(Terminate)
    HOPLAN_EGL_SYM(BindAPI)
    HOPLAN_EGL_SYM(ChooseConfig)
    HOPLAN_EGL_SYM(CreateContext)
    HOPLAN_EGL_SYM(DestroyContext)
    HOPLAN_EGL_SYM(MakeCurrent)
    HOPLAN_EGL_SYM(CreatePbufferSurface)
    HOPLAN_EGL_SYM(DestroySurface)
#undef HOPLAN_EGL_SYM
    QueryDevicesEXT = reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(GetProcAddress("eglQueryDevicesEXT"));
    QueryDeviceStringEXT =
        reinterpret_cast<PFNEGLQUERYDEVICESTRINGEXTPROC>(GetProcAddress("eglQueryDeviceStringEXT"));
    GetPlatformDisplayEXT =
        reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(GetProcAddress("eglGetPlatformDisplayEXT"));
    return {};
  }
};

std::string egl_error_name(EGLint e) {
  switch (e) {
    case EGL_SUCCESS: return "EGL_SUCCESS";
    case EGL_NOT_INITIALIZED: return "EGL_NOT_INITIALIZED";
    case EGL_BAD_ACCESS: return "EGL_BAD_ACCESS";
    case EGL_BAD_ALLOC: return "EGL_BAD_ALLOC";
    case EGL_BAD_ATTRIBUTE: return "EGL_BAD_ATTRIBUTE";
    case EGL_BAD_CONFIG: return "EGL_BAD_CONFIG";
    case EGL_BAD_CONTEXT: return "EGL_BAD_CONTEXT";
    case EGL_BAD_DISPLAY: return "EGL_BAD_DISPLAY";
    case EGL_BAD_MATCH: return "EGL_BAD_MATCH";
    case EGL_BAD_PARAMETER: return "EGL_BAD_PARAMETER";
    case EGL_BAD_SURFACE: return "EGL_BAD_SURFACE";
    default: {
      char buf[32];
      std::snprintf(buf, sizeof buf, "EGL error 0x%04x", e);
      return buf;
    }
  }
}

void* egl_proc(const char* name, void* user) {
  return reinterpret_cast<void*>(static_cast<EglLib*>(user)->GetProcAddress(name));
}

class EglContext final : public Context {
 public:
  EglContext(EglLib* lib, EGLDisplay display, EGLContext context, EGLSurface surface)
      : lib_(lib), display_(display), context_(context), surface_(surface) {}
  ~EglContext() override {
    if (Context::current() == this) lib_->MakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    if (surface_ != EGL_NO_SURFACE) lib_->DestroySurface(display_, surface_);
    lib_->DestroyContext(display_, context_);
    // The display is not terminated: EGL displays are per-process singletons and other
    // contexts may share it.
  }
  void bind_platform() override {
    if (!lib_->MakeCurrent(display_, surface_, surface_, context_))
      throw std::runtime_error("eglMakeCurrent failed (" + egl_error_name(lib_->GetError()) +
                               "): a GL context is current on one thread at a time; use a GL planner or op on the thread that "
                               "made it");
  }
  void reload_api() override {
    std::string missing;
    load_api(api(), egl_proc, lib_, missing);
  }
  using Context::mark_current;
  void set_info(ContextInfo info) { info_ = std::move(info); }

 private:
  EglLib* lib_;
  EGLDisplay display_;
  EGLContext context_;
  EGLSurface surface_;
};

// Creates a 4.3 core context on an initialised display and makes it current.
std::unique_ptr<Context> egl_create(EglLib* egl, EGLDisplay dpy, Path path, std::string detail,
                                    DeviceKind device, std::string& reason) {
  EGLint major = 0, minor = 0;
  if (!egl->Initialize(dpy, &major, &minor)) {
    reason = "eglInitialize failed: " + egl_error_name(egl->GetError());
    return nullptr;
  }
  if (!egl->BindAPI(EGL_OPENGL_API)) {
    reason = "eglBindAPI(EGL_OPENGL_API) failed: " + egl_error_name(egl->GetError()) +
             " (this EGL has no desktop OpenGL)";
    return nullptr;
  }
  const char* exts = egl->QueryString(dpy, EGL_EXTENSIONS);
  const bool no_config = has_token(exts, "EGL_KHR_no_config_context");
  const bool surfaceless = has_token(exts, "EGL_KHR_surfaceless_context");
  EGLConfig config = nullptr;
  if (!no_config || !surfaceless) {
    const EGLint cfg_attrs[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_NONE};
    EGLint count = 0;
    if (!egl->ChooseConfig(dpy, cfg_attrs, &config, 1, &count) || count < 1) {
      reason = "no EGL config with OpenGL + pbuffer: " + egl_error_name(egl->GetError());
      return nullptr;
    }
  }
  const EGLint ctx_attrs[] = {EGL_CONTEXT_MAJOR_VERSION, 4, EGL_CONTEXT_MINOR_VERSION, 3,
                              EGL_CONTEXT_OPENGL_PROFILE_MASK, EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT, EGL_NONE};
  EGLContext ctx = egl->CreateContext(dpy, no_config ? EGL_NO_CONFIG_KHR : config, EGL_NO_CONTEXT, ctx_attrs);
  if (ctx == EGL_NO_CONTEXT) {
    reason = "eglCreateContext(OpenGL 4.3 core) failed: " + egl_error_name(egl->GetError());
    return nullptr;
  }
  EGLSurface surface = EGL_NO_SURFACE;
  if (!surfaceless) {  // the TFLite order: surfaceless first, else a 1x1 pbuffer
    const EGLint pb_attrs[] = {EGL_WIDTH, 1, EGL_HEIGHT, 1, EGL_NONE};
    surface = egl->CreatePbufferSurface(dpy, config, pb_attrs);
    if (surface == EGL_NO_SURFACE) {
      reason = "eglCreatePbufferSurface(1x1) failed: " + egl_error_name(egl->GetError());
      egl->DestroyContext(dpy, ctx);
      return nullptr;
    }
  }
  if (!egl->MakeCurrent(dpy, surface, surface, ctx)) {
    reason = "eglMakeCurrent failed: " + egl_error_name(egl->GetError());
    if (surface != EGL_NO_SURFACE) egl->DestroySurface(dpy, surface);
    egl->DestroyContext(dpy, ctx);
    return nullptr;
  }
  auto context = std::make_unique<EglContext>(egl, dpy, ctx, surface);
  context->mark_current();
  ContextInfo info;
  info.path = path;
  info.platform_detail = "EGL " + std::to_string(major) + "." + std::to_string(minor) + ", " + detail +
                         (surfaceless ? ", surfaceless" : ", 1x1 pbuffer");
  reason = finish_open(info, egl_proc, egl, device);
  if (!reason.empty()) return nullptr;  // the destructor releases it
  context->set_info(std::move(info));
  return context;
}

std::unique_ptr<Context> open_egl_device(DeviceKind device, std::string& reason) {
  EglLib* egl = EglLib::get(reason);
  if (!egl) return nullptr;
  const char* client_exts = egl->QueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  if (!egl->QueryDevicesEXT || !egl->GetPlatformDisplayEXT ||
      !has_token(client_exts, "EGL_EXT_platform_device")) {
    reason = "EGL lacks EGL_EXT_device_enumeration / EGL_EXT_platform_device";
    return nullptr;
  }
  EGLint count = 0;
  if (!egl->QueryDevicesEXT(0, nullptr, &count) || count == 0) {
    reason = "eglQueryDevicesEXT found no devices (for NVIDIA in a container: the glvnd ICD "
             "/usr/share/glvnd/egl_vendor.d/10_nvidia.json and the driver's GL libraries must be present)";
    return nullptr;
  }
  std::vector<EGLDeviceEXT> devices(static_cast<std::size_t>(count));
  egl->QueryDevicesEXT(count, devices.data(), &count);
  // Hardware devices first under auto; software (EGL_MESA_device_software) last.
  std::vector<std::pair<int, bool>> order;
  for (int i = 0; i < count; ++i) {
    const char* dexts = egl->QueryDeviceStringEXT ? egl->QueryDeviceStringEXT(devices[i], EGL_EXTENSIONS) : nullptr;
    order.emplace_back(i, has_token(dexts, "EGL_MESA_device_software"));
  }
  std::stable_sort(order.begin(), order.end(), [](auto a, auto b) { return !a.second && b.second; });
  std::ostringstream why;
  for (auto [i, software] : order) {
    const std::string name = "device " + std::to_string(i) + " of " + std::to_string(count) +
                             (software ? " (EGL_MESA_device_software)" : "");
    if ((device == DeviceKind::Gpu && software) || (device == DeviceKind::Cpu && !software)) {
      why << name << ": skipped for --gl-device " << to_string(device) << "; ";
      continue;
    }
    EGLDisplay dpy = egl->GetPlatformDisplayEXT(EGL_PLATFORM_DEVICE_EXT, devices[static_cast<std::size_t>(i)], nullptr);
    if (dpy == EGL_NO_DISPLAY) {
      why << name << ": eglGetPlatformDisplayEXT failed (" << egl_error_name(egl->GetError()) << "); ";
      continue;
    }
    std::string r;
    if (auto ctx = egl_create(egl, dpy, Path::EglDevice, name, device, r)) return ctx;
    why << name << ": " << r << "; ";
  }
  reason = why.str();
  if (reason.size() >= 2) reason.resize(reason.size() - 2);
  return nullptr;
}

std::unique_ptr<Context> open_egl_surfaceless(DeviceKind device, std::string& reason) {
  EglLib* egl = EglLib::get(reason);
  if (!egl) return nullptr;
  const char* client_exts = egl->QueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  if (!egl->GetPlatformDisplayEXT || !has_token(client_exts, "EGL_MESA_platform_surfaceless")) {
    reason = "EGL lacks EGL_MESA_platform_surfaceless (it is Mesa's)";
    return nullptr;
  }
  // Mesa picks its driver at eglInitialize: ask it for llvmpipe when a CPU is wanted.
  if (device == DeviceKind::Cpu) setenv("LIBGL_ALWAYS_SOFTWARE", "1", 0);
  EGLDisplay dpy = egl->GetPlatformDisplayEXT(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
  if (dpy == EGL_NO_DISPLAY) {
    reason = "eglGetPlatformDisplayEXT(SURFACELESS_MESA) failed: " + egl_error_name(egl->GetError());
    return nullptr;
  }
  return egl_create(egl, dpy, Path::EglSurfaceless, "Mesa surfaceless platform", device, reason);
}

// ---------------------------------------------------------------- OSMesa
// Declared here rather than through <GL/osmesa.h>, which drags in the legacy <GL/gl.h>.
using OSMesaContextHandle = struct osmesa_context*;
constexpr int kOsmesaFormat = 0x22, kOsmesaDepthBits = 0x30, kOsmesaStencilBits = 0x31,
              kOsmesaAccumBits = 0x32, kOsmesaProfile = 0x33, kOsmesaCoreProfile = 0x34,
              kOsmesaMajor = 0x36, kOsmesaMinor = 0x37;

struct OsmesaLib {
  void* handle = nullptr;
  OSMesaContextHandle (*CreateContextAttribs)(const int*, OSMesaContextHandle) = nullptr;
  GLboolean (*MakeCurrent)(OSMesaContextHandle, void*, GLenum, GLsizei, GLsizei) = nullptr;
  void (*DestroyContext)(OSMesaContextHandle) = nullptr;
  void* (*GetProcAddress)(const char*) = nullptr;

  static OsmesaLib* get(std::string& error) {
    static OsmesaLib lib;
    static std::string load_error = lib.load();
    error = load_error;
    return load_error.empty() ? &lib : nullptr;
  }

 private:
  std::string load() {
    for (const char* name : {"libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so"}) {
      handle = dlopen(name, RTLD_NOW | RTLD_LOCAL);
      if (handle) break;
    }
    if (!handle) {
      return "cannot load libOSMesa.so.8 (install libosmesa6; Mesa removed OSMesa in 25.1, use EGL there)";
    }
    CreateContextAttribs = reinterpret_cast<decltype(CreateContextAttribs)>(dlsym(handle, "OSMesaCreateContextAttribs"));
    MakeCurrent = reinterpret_cast<decltype(MakeCurrent)>(dlsym(handle, "OSMesaMakeCurrent"));
    DestroyContext = reinterpret_cast<decltype(DestroyContext)>(dlsym(handle, "OSMesaDestroyContext"));
    GetProcAddress = reinterpret_cast<decltype(GetProcAddress)>(dlsym(handle, "OSMesaGetProcAddress"));
    if (!CreateContextAttribs || !MakeCurrent || !DestroyContext || !GetProcAddress) {
      return "libOSMesa lacks OSMesaCreateContextAttribs/MakeCurrent/GetProcAddress (too old for core profiles)";
    }
    return {};
  }
};

void* osmesa_proc(const char* name, void* user) { return static_cast<OsmesaLib*>(user)->GetProcAddress(name); }

class OsmesaContext final : public Context {
 public:
  OsmesaContext(OsmesaLib* lib, OSMesaContextHandle ctx) : lib_(lib), ctx_(ctx) {}
  ~OsmesaContext() override { lib_->DestroyContext(ctx_); }
  bool bind() { return lib_->MakeCurrent(ctx_, pixel_, GL_UNSIGNED_BYTE, 1, 1); }
  void bind_platform() override {
    if (!bind()) throw std::runtime_error("OSMesaMakeCurrent failed: could not make the OSMesa context current on this thread");
  }
  void reload_api() override {
    std::string missing;
    load_api(api(), osmesa_proc, lib_, missing);
  }
  using Context::mark_current;
  void set_info(ContextInfo info) { info_ = std::move(info); }

 private:
  OsmesaLib* lib_;
  OSMesaContextHandle ctx_;
  unsigned char pixel_[4] = {0, 0, 0, 0};  // OSMesa needs a colour buffer; compute never reads it
};

std::unique_ptr<Context> open_osmesa(DeviceKind device, std::string& reason) {
  if (device == DeviceKind::Gpu) {
    reason = "OSMesa renders on the CPU only, but --gl-device gpu asks for a hardware GPU";
    return nullptr;
  }
  OsmesaLib* lib = OsmesaLib::get(reason);
  if (!lib) return nullptr;
  const int attrs[] = {kOsmesaFormat, GL_RGBA, kOsmesaDepthBits, 0, kOsmesaStencilBits, 0, kOsmesaAccumBits, 0,
                       kOsmesaProfile, kOsmesaCoreProfile, kOsmesaMajor, 4, kOsmesaMinor, 3, 0};
  OSMesaContextHandle ctx = lib->CreateContextAttribs(attrs, nullptr);
  if (!ctx) {
    reason = "OSMesaCreateContextAttribs(OpenGL 4.3 core) failed";
    return nullptr;
  }
  auto context = std::make_unique<OsmesaContext>(lib, ctx);
  if (!context->bind()) {
    reason = "OSMesaMakeCurrent failed";
    return nullptr;
  }
  context->mark_current();
  ContextInfo info;
  info.path = Path::OSMesa;
  info.platform_detail = "OSMesa, 1x1 RGBA buffer";
  reason = finish_open(info, osmesa_proc, lib, device);
  if (!reason.empty()) return nullptr;
  context->set_info(std::move(info));
  return context;
}

}  // namespace

std::unique_ptr<Context> Context::open(const ContextOptions& options, std::vector<std::string>* attempts) {
  std::vector<Path> order;
  if (options.path == Path::Auto) {
    order = {Path::EglDevice, Path::EglSurfaceless, Path::OSMesa};
  } else {
    order = {options.path};
  }
  std::vector<std::string> log;
  Context* previous = Context::current();
  for (Path p : order) {
    std::string reason;
    std::unique_ptr<Context> ctx;
    switch (p) {
      case Path::EglDevice: ctx = open_egl_device(options.device, reason); break;
      case Path::EglSurfaceless: ctx = open_egl_surfaceless(options.device, reason); break;
      case Path::OSMesa: ctx = open_osmesa(options.device, reason); break;
      case Path::Auto: break;
    }
    if (ctx) {
      log.push_back(std::string(to_string(p)) + ": opened " + ctx->info().renderer);
      if (attempts) *attempts = log;
      return ctx;
    }
    log.push_back(std::string(to_string(p)) + ": " + reason);
  }
  if (attempts) *attempts = log;
  if (previous && Context::current() != previous) previous->make_current();  // a failed try unbinds it
  std::string msg = "no OpenGL 4.3 context opened (--gl " + std::string(to_string(options.path)) +
                    ", --gl-device " + to_string(options.device) + "):";
  for (const auto& l : log) msg += "\n  " + l;
  throw Unavailable(msg);
}

}  // namespace hoplan::gl
