#pragma once
// KernelScratch's members, for the one .cpp that defines a kernel's Buffers:
//   struct RasterScanBuffers { ... };
//   template class KernelScratch<RasterScanBuffers>;
#include "kernels/scratch.h"

namespace hoplan::kernels {

template <class Buffers>
KernelScratch<Buffers>::KernelScratch() : buffers_(std::make_unique<Buffers>()) {}
template <class Buffers>
KernelScratch<Buffers>::~KernelScratch() = default;
template <class Buffers>
KernelScratch<Buffers>::KernelScratch(KernelScratch&&) noexcept = default;
template <class Buffers>
KernelScratch<Buffers>& KernelScratch<Buffers>::operator=(KernelScratch&&) noexcept = default;

}  // namespace hoplan::kernels
