#pragma once
// `hoplan report RUN`: an HTML report of a simulation run a person can browse: the score
// tables, a page per scenario run with its metric scores, time series (speed against
// the limit, TTC against 0.95 s, longitudinal acceleration against the comfort bounds)
// as inline SVG, and a BEV playback (PNG frames with a slider: map, agents, the
// simulated ego, its plan and the expert's path).
#include <string>

namespace hoplan::report {

struct ReportOptions {
  std::string run_dir;
  int max_playbacks = 14;  // scenario runs that get BEV frames (the first per type and challenge)
  int frame_step = 10;     // iterations between frames
};

// Returns the path of index.html.
std::string write_html_report(const ReportOptions& options);

}  // namespace hoplan::report
