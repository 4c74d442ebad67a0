#pragma once
// A one-line progress bar with rate and ETA on stderr (redrawn in place on a terminal,
// a line per 10 % otherwise).
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <string>

namespace hoplan::cli {

class ProgressBar {
 public:
  explicit ProgressBar(std::string what) : what_(std::move(what)), start_(std::chrono::steady_clock::now()), tty_(isatty(2)) {}
  void update(int done, int total) {
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    const double rate = secs > 0.0 ? done / secs : 0.0;
    const double eta = rate > 0.0 ? (total - done) / rate : 0.0;
    const int width = 30, filled = total > 0 ? width * done / total : width;
    if (!tty_ && done != total && (total < 10 || done % (total / 10) != 0)) return;
    std::fprintf(stderr, "%s[%s%s] %d/%d %s  %.1f/s  ETA %.0f s%s", tty_ ? "\r" : "", std::string(static_cast<size_t>(filled), '#').c_str(),
                 std::string(static_cast<size_t>(width - filled), '.').c_str(), done, total, what_.c_str(), rate, eta,
                 tty_ && done != total ? "" : "\n");
    std::fflush(stderr);
  }

 private:
  std::string what_;
  std::chrono::steady_clock::time_point start_;
  bool tty_;
};

}  // namespace hoplan::cli
