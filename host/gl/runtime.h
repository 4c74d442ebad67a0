#pragma once
// The GL compute runtime: a context, its program cache and dispatch. Ops take a
// Runtime& (no global GL state beyond the current-context table).
#include <algorithm>
#include <array>
#include <initializer_list>
#include <memory>
#include <string>
#include <vector>

#include "host/gl/buffer.h"
#include "host/gl/context.h"
#include "host/gl/program.h"

namespace hoplan::gl {

class Runtime {
 public:
  // Opens a context (see Context::open) and keeps the attempt log for reports.
  explicit Runtime(const ContextOptions& options);
  ~Runtime();
  Runtime(const Runtime&) = delete;
  Runtime& operator=(const Runtime&) = delete;

  const ContextInfo& info() const { return context_->info(); }
  const Limits& limits() const { return context_->info().limits; }
  const std::vector<std::string>& attempts() const { return attempts_; }
  ProgramCache& programs() { return programs_; }

  // Makes this runtime's context current on the calling thread (a no-op when it is). An
  // owner of several runtimes, or one used from another thread than the one that made it,
  // calls this before its GL work: GL calls go to the thread's current context.
  void make_current() const;

  // A 2D local size of at most `want` x `want`, clamped to this GL's limits.
  std::array<int, 3> local_size_2d(int want = 16) const;

  // Dispatches ceil(global / local) groups and issues the barrier that makes the
  // results visible to the next dispatch and to read-back (GL_ALL_BARRIER_BITS).
  void dispatch(const Program& program, std::array<int, 3> global);
  void bind(const Buffer& buffer, GLuint binding) const { buffer.bind(binding, limits().max_ssbo_size); }
  // Binds buffers[i] to SSBO binding i and makes `program` current (set uniforms next).
  void use(const Program& program, std::initializer_list<const Buffer*> buffers) const;
  // The same with parts of buffers (BufferRange; `whole(b)` for all of one).
  void use(const Program& program, std::initializer_list<BufferRange> ranges) const;
  std::size_t ssbo_alignment() const { return static_cast<std::size_t>(std::max(4, limits().ssbo_offset_alignment)); }
  void finish() const { api().Finish(); }

 private:
  std::vector<std::string> attempts_;
  std::unique_ptr<Context> context_;
  ProgramCache programs_;
};

}  // namespace hoplan::gl
