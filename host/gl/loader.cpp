#include <cstdio>
#include <stdexcept>

#include "host/gl/gl_api.h"

namespace hoplan::gl {

bool load_api(Api& out, ProcLoader loader, void* user, std::string& missing) {
  Api api;
  missing.clear();
#define HOPLAN_GL_LOAD(type, name)                                               \
  api.name = reinterpret_cast<type>(loader("gl" #name, user));                   \
  if (!api.name) missing += std::string(missing.empty() ? "" : ", ") + "gl" #name;
  HOPLAN_GL_FUNCTIONS(HOPLAN_GL_LOAD)
#undef HOPLAN_GL_LOAD
  if (!missing.empty()) return false;
  out = api;
  return true;
}

Api& api() {
  // Per thread, as the context it was loaded for is current per thread (Context::make_current).
  thread_local Api table;
  return table;
}

void check_error(const char* what) {
  const GLenum err = api().GetError();
  if (err != GL_NO_ERROR) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "0x%04x", err);
    throw std::runtime_error(std::string(what) + ": GL error " + buf);
  }
}

}  // namespace hoplan::gl
