// The command line's registry: every subcommand, and the GL flags they share.
#include "host/cli/commands.h"

namespace hoplan::cli {

void GlFlags::add_to(CLI::App& app) {
  app.add_option("--gl", path, "GL path: auto | egl-device | egl-surfaceless | osmesa (env HOPLAN_GL)");
  app.add_option("--gl-device", device, "GL device: auto | cpu (software) | gpu (hardware) (env HOPLAN_GL_DEVICE)");
}

gl::ContextOptions GlFlags::options() const {
  gl::ContextOptions o = gl::ContextOptions::from_environment();
  if (!path.empty()) o.path = gl::parse_path(path);
  if (!device.empty()) o.device = gl::parse_device(device);
  return o;
}

void add_all(CLI::App& app) {
  add_info(app);
  add_demo(app);
  add_solve(app);
  add_infer(app);
  add_plan(app);
  add_synth(app);
  add_scenarios(app);
  add_render(app);
  add_simulate(app);
  add_merge(app);
  add_report(app);
  add_cache(app);
}

}  // namespace hoplan::cli
