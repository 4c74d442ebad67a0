// hoplan report: an HTML report of a run.
#include <iostream>
#include <memory>

#include "host/cli/commands.h"
#include "host/report/html_report.h"

namespace hoplan::cli {

void add_report(CLI::App& app) {
  auto* report = app.add_subcommand("report", "Write an HTML report of a run: tables, per-scenario time series and BEV playback");
  auto r = std::make_shared<report::ReportOptions>();
  report->add_option("run", r->run_dir, "Run directory")->required();
  report->add_option("--playbacks", r->max_playbacks, "How many scenario runs get BEV frames (one per type and challenge first)");
  report->callback([r] { std::cout << "wrote " << report::write_html_report(*r) << "\n"; });
}

}  // namespace hoplan::cli
