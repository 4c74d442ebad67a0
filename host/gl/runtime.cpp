#include "host/gl/runtime.h"

#include <algorithm>
#include <stdexcept>

namespace hoplan::gl {

Runtime::Runtime(const ContextOptions& options) : context_(Context::open(options, &attempts_)) {}

Runtime::~Runtime() {
  make_current();
  programs_.clear();  // programs die while their context is current
  context_.reset();
}

void Runtime::make_current() const {
  if (Context::current() != context_.get()) context_->make_current();
}

std::array<int, 3> Runtime::local_size_2d(int want) const {
  const Limits& l = limits();
  int x = std::min(want, l.max_workgroup_size[0]);
  int y = std::min(want, l.max_workgroup_size[1]);
  while (x * y > l.max_workgroup_invocations) (x >= y ? x : y) /= 2;
  return {std::max(x, 1), std::max(y, 1), 1};
}

void Runtime::use(const Program& program, std::initializer_list<const Buffer*> buffers) const {
  GLuint binding = 0;
  for (const Buffer* b : buffers) bind(*b, binding++);
  api().UseProgram(program.id);
}

void Runtime::use(const Program& program, std::initializer_list<BufferRange> ranges) const {
  GLuint binding = 0;
  for (const BufferRange& r : ranges) {
    if (r.bytes == 0) bind(*r.buffer, binding++);
    else r.buffer->bind_range(binding++, r.offset, r.bytes, limits().max_ssbo_size);
  }
  api().UseProgram(program.id);
}

void Runtime::dispatch(const Program& program, std::array<int, 3> global) {
  const Limits& l = limits();
  GLuint groups[3];
  for (int i = 0; i < 3; ++i) {
    if (global[i] <= 0) return;  // nothing to do
    const int g = (global[i] + program.local_size[i] - 1) / program.local_size[i];
    if (g > l.max_workgroup_count[i]) {
      throw std::runtime_error(program.label + ": " + std::to_string(g) + " workgroups along axis " +
                               std::to_string(i) + " exceed GL_MAX_COMPUTE_WORK_GROUP_COUNT " +
                               std::to_string(l.max_workgroup_count[i]));
    }
    groups[i] = static_cast<GLuint>(g);
  }
  Api& gl = api();
  gl.UseProgram(program.id);
  gl.DispatchCompute(groups[0], groups[1], groups[2]);
  gl.MemoryBarrier(GL_ALL_BARRIER_BITS);
  check_error(program.label.c_str());
}

}  // namespace hoplan::gl
