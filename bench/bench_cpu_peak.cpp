// The CPU's measured FP32 FMA peak, per thread and with threads side by side: 16
// independent fused multiply-add chains a thread (AVX-512, else AVX2), nothing else. The
// yardstick of the CPU rows' GFLOP/s, and a check of the machine: on a VM whose vCPUs
// come and go as whole cores, the 2-thread row per thread falls below the 1-thread row
// when the host shares a core between them (bench/README.md, "the VM's states").
#include <benchmark/benchmark.h>

#include <immintrin.h>

namespace hoplan::bench {
namespace {

// kChains independent chains of one register each, step r: a = a * b + c (one FMA).
template <typename V, V (*Fma)(V, V, V), V (*Set)(float)>
__attribute__((always_inline)) inline double chains(long rounds) {
  constexpr int kChains = 16;
  V a[kChains];
  for (int i = 0; i < kChains; ++i) a[i] = Set(1.0f + 1e-7f * static_cast<float>(i));
  const V b = Set(0.9999999f), c = Set(1e-8f);
  for (long r = 0; r < rounds; ++r) {
#pragma GCC unroll 16
    for (int i = 0; i < kChains; ++i) a[i] = Fma(a[i], b, c);
  }
  for (int i = 0; i < kChains; ++i) benchmark::DoNotOptimize(a[i]);
  return 2.0 * kChains * (sizeof(V) / sizeof(float)) * static_cast<double>(rounds);
}

__attribute__((target("avx512f"))) __m512 fma16(__m512 a, __m512 b, __m512 c) { return _mm512_fmadd_ps(a, b, c); }
__attribute__((target("avx512f"))) __m512 set16(float x) { return _mm512_set1_ps(x); }
__attribute__((target("avx2,fma"))) __m256 fma8(__m256 a, __m256 b, __m256 c) { return _mm256_fmadd_ps(a, b, c); }
__attribute__((target("avx2,fma"))) __m256 set8(float x) { return _mm256_set1_ps(x); }

__attribute__((target("avx512f"))) double fma_avx512(long rounds) { return chains<__m512, fma16, set16>(rounds); }
__attribute__((target("avx2,fma"))) double fma_avx2(long rounds) { return chains<__m256, fma8, set8>(rounds); }

void BM_cpu_fma_peak(benchmark::State& state) {
  const bool avx512 = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("fma");
  if (!avx512 && !(__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma"))) {
    state.SkipWithError("no AVX2 + FMA");
    return;
  }
  constexpr long kRounds = 1 << 20;
  double flops = 0.0;
  for (auto _ : state) flops += avx512 ? fma_avx512(kRounds) : fma_avx2(kRounds);
  // Per thread (the average over a Threads(n) row's threads), so rows compare directly.
  state.counters["GFLOP/s/thread"] =
      benchmark::Counter(flops * 1e-9, benchmark::Counter::Flags(benchmark::Counter::kIsRate | benchmark::Counter::kAvgThreads));
  state.SetLabel(avx512 ? "AVX-512" : "AVX2");
}

BENCHMARK(BM_cpu_fma_peak)->Threads(1)->UseRealTime()->MinTime(0.3);
BENCHMARK(BM_cpu_fma_peak)->Threads(2)->UseRealTime()->MinTime(0.3);

}  // namespace
}  // namespace hoplan::bench

BENCHMARK_MAIN();
