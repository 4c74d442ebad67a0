// Sanitizer builds only: LeakSanitizer suppressions for allocations that the GL
// drivers (Mesa's llvmpipe, LLVM's JIT, OSMesa, glvnd) keep for the life of the
// process. None of hoplan's own allocations are suppressed.
extern "C" const char* __lsan_default_suppressions();
extern "C" const char* __lsan_default_suppressions() {
  return "leak:libLLVM\n"
         "leak:libgallium\n"
         "leak:libEGL_mesa\n"
         "leak:libGLX_mesa\n"
         "leak:libglapi\n"
         "leak:libOSMesa\n"
         "leak:libGLdispatch\n"
         "leak:swrast_dri\n"
         "leak:libdrm\n";
}
