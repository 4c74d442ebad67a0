#pragma once
// GPU time between two points in the command stream, from GL_TIMESTAMP queries
// (glQueryCounter records the time once all earlier commands have fully completed).
#include "host/gl/gl_api.h"

namespace hoplan::gl {

class GpuTimer {
 public:
  GpuTimer();
  ~GpuTimer();
  GpuTimer(const GpuTimer&) = delete;
  GpuTimer& operator=(const GpuTimer&) = delete;

  // False when GL_QUERY_COUNTER_BITS is 0: this GL has no useful timer.
  static bool available();
  void start();
  void stop();
  // Blocks until both results are available; nanoseconds between start and stop.
  double elapsed_ns() const;

 private:
  GLuint queries_[2] = {0, 0};
};

}  // namespace hoplan::gl
