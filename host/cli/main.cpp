// hoplan: the planner runtime's command line.
#include <csignal>
#include <iostream>

#include "host/cli/commands.h"
#include "host/solver/post_solver.h"

int main(int argc, char** argv) {
  CLI::App app{"hoplan: Imitation with Spatial-Temporal Heatmap, GLSL compute + reference CPU kernels"};
  app.require_subcommand(1);
  hoplan::cli::add_all(app);
  // A file-size limit then fails the write that meets it (and names it) instead of
  // killing the process half-way through a run.
  std::signal(SIGXFSZ, SIG_IGN);
  hoplan::solver::keep_freed_memory();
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
