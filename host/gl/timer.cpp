#include "host/gl/timer.h"

namespace hoplan::gl {

GpuTimer::GpuTimer() { api().GenQueries(2, queries_); }
GpuTimer::~GpuTimer() {
  if (api().DeleteQueries) api().DeleteQueries(2, queries_);
}

bool GpuTimer::available() {
  GLint bits = 0;
  api().GetQueryiv(GL_TIMESTAMP, GL_QUERY_COUNTER_BITS, &bits);
  return bits > 0;
}

void GpuTimer::start() { api().QueryCounter(queries_[0], GL_TIMESTAMP); }
void GpuTimer::stop() { api().QueryCounter(queries_[1], GL_TIMESTAMP); }

double GpuTimer::elapsed_ns() const {
  GLuint64 t0 = 0, t1 = 0;  // always 64-bit results
  api().GetQueryObjectui64v(queries_[0], GL_QUERY_RESULT, &t0);
  api().GetQueryObjectui64v(queries_[1], GL_QUERY_RESULT, &t1);
  return static_cast<double>(t1 - t0);
}

}  // namespace hoplan::gl
