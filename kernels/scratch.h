#pragma once
// A kernel's working buffers, owned by the caller and reused between calls
// (docs/conventions.md: no kernel keeps scratch of its own). `Buffers` is declared here
// and defined only in the kernel's .cpp, which also instantiates the class
// (kernels/detail/scratch_impl.h): callers hold one without seeing what is in it.
#include <memory>
#include <optional>

namespace hoplan::kernels {

template <class Buffers>
class KernelScratch {
 public:
  KernelScratch();
  ~KernelScratch();
  KernelScratch(KernelScratch&&) noexcept;
  KernelScratch& operator=(KernelScratch&&) noexcept;
  Buffers& buffers() { return *buffers_; }

 private:
  std::unique_ptr<Buffers> buffers_;
};

// The caller's scratch's buffers, or those of one made in `local` for this call only (a
// kernel called without scratch allocates them, and nothing else does).
template <class Buffers>
Buffers& buffers_of(KernelScratch<Buffers>* given, std::optional<KernelScratch<Buffers>>& local) {
  return (given ? *given : local.emplace()).buffers();
}

}  // namespace hoplan::kernels
