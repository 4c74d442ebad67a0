#pragma once
// Shared GL state for benchmarks: one runtime per process, opened on first use.
#include <benchmark/benchmark.h>

#include <memory>

#include "host/ops/device.h"

namespace hoplan::bench {

// nullptr (after reporting why through state.SkipWithError) when no context opens.
std::shared_ptr<gl::Runtime> gl_runtime(benchmark::State& state);

}  // namespace hoplan::bench
