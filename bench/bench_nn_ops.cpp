// The network's small ops at hoplan-r50 shapes: CPU kernels (kernels/pool2d, upsample2x,
// linear, activation, concat) vs their GLSL twins (wall time with transfers).
#include <benchmark/benchmark.h>

#include <chrono>

#include "bench/gl_bench.h"
#include "host/ops/nn_ops.h"
#include "tests/equivalence/harness.h"

namespace hoplan::bench {
namespace {

Tensor random_tensor(Shape s) {
  testing::Random r(2);
  Tensor t(s);
  for (float& v : t.storage()) v = static_cast<float>(r.uniform(-1, 1));
  return t;
}

enum Op { kMaxPool, kGlobalAvg, kUpsampleBilinear, kLinear, kSigmoid, kConcat };

void run_op(ops::NnOps& ops, Op op, const Tensor& a, const Tensor& b, const Tensor& w, Tensor& out) {
  switch (op) {
    case kMaxPool: ops.max_pool2d(a, {3, 2, 1}, out); break;                    // ResNet stem pool
    case kGlobalAvg: ops.global_avg_pool(a, out); break;
    case kUpsampleBilinear: ops.upsample2x(a, kernels::UpsampleMode::Bilinear, out); break;
    case kLinear: ops.linear(a, w, {}, true, out); break;
    case kSigmoid: out = a; ops.sigmoid(out); break;
    case kConcat: ops.concat_channels(a, b, out); break;
  }
}

struct OpCase {
  const char* name;
  Op op;
  Shape a, b, w;
};
const OpCase kCases[] = {
    {"max_pool2d_64@112", kMaxPool, {1, 64, 112, 112}, {}, {}},
    {"global_avg_pool_2048@7", kGlobalAvg, {1, 2048, 7, 7}, {}, {}},
    {"upsample2x_bilinear_32@112", kUpsampleBilinear, {1, 32, 112, 112}, {}, {}},
    {"linear_2048-256", kLinear, {1, 2048, 1, 1}, {}, {256, 2048, 1, 1}},
    {"sigmoid_16x448x448", kSigmoid, {1, 16, 448, 448}, {}, {}},
    {"concat_32+32@224", kConcat, {1, 32, 224, 224}, {1, 32, 224, 224}, {}},
};

void BM_nn_op(benchmark::State& state, OpCase c, bool gl) {
  ops::ComputeDevice device;
  if (gl) {
    auto rt = gl_runtime(state);
    if (!rt) return;
    device = ops::ComputeDevice::on(rt);
    state.SetLabel(rt->info().renderer + " (wall, with transfers)");
  }
  ops::NnOps nn(device);
  const Tensor a = random_tensor(c.a);
  const Tensor b = c.b[0] ? random_tensor(c.b) : Tensor();
  const Tensor w = c.w[0] ? random_tensor(c.w) : Tensor();
  Tensor out;
  run_op(nn, c.op, a, b, w, out);
  for (auto _ : state) {
    run_op(nn, c.op, a, b, w, out);
    benchmark::DoNotOptimize(out.data());
  }
}

const bool registered = [] {
  for (const OpCase& c : kCases) {
    benchmark::RegisterBenchmark((std::string("BM_nn_cpu/") + c.name).c_str(), BM_nn_op, c, false)
        ->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark((std::string("BM_nn_gl/") + c.name).c_str(), BM_nn_op, c, true)
        ->UseRealTime()->Iterations(3)->Unit(benchmark::kMicrosecond);
  }
  return true;
}();

}  // namespace
}  // namespace hoplan::bench

BENCHMARK_MAIN();
