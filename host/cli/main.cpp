// hoplan: the planner runtime's command line.
#include <csignal>
#include <iostream>

#include "host/cli/commands.h"

namespace hoplan::cli {

void GlFlags::add_to(CLI::App& app) {
  app.add_option("--gl", path, "GL path: auto | egl-device | egl-surfaceless | osmesa (env HOPLAN_GL)");
  app.add_option("--device", device, "GL device: auto | cpu (software) | gpu (hardware) (env HOPLAN_DEVICE)");
}

gl::ContextOptions GlFlags::options() const {
  gl::ContextOptions o = gl::ContextOptions::from_environment();
  if (!path.empty()) o.path = gl::parse_path(path);
  if (!device.empty()) o.device = gl::parse_device(device);
  return o;
}

}  // namespace hoplan::cli

int main(int argc, char** argv) {
  CLI::App app{"hoplan: Imitation with Spatial-Temporal Heatmap, GLSL compute + reference CPU kernels"};
  app.require_subcommand(1);
  hoplan::cli::add_info(app);
  hoplan::cli::add_demo(app);
  hoplan::cli::add_solve(app);
  hoplan::cli::add_infer(app);
  hoplan::cli::add_plan(app);
  hoplan::cli::add_synth(app);
  hoplan::cli::add_scenarios(app);
  hoplan::cli::add_render(app);
  hoplan::cli::add_simulate(app);
  hoplan::cli::add_cache(app);
  // A file-size limit then fails the write that meets it (and names it) instead of
  // killing the process half-way through a run.
  std::signal(SIGXFSZ, SIG_IGN);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const hoplan::cli::PartialFailure& e) {
    std::cerr << "hoplan: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "hoplan: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
