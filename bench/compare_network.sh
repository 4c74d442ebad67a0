#!/usr/bin/env bash
# hoplan's CPU forward against libtorch's, each benchmark in its own process (their
# thread pools never meet), alternating for a few rounds: medians per row, and per round
# the ratio of libtorch's fastest variant to hoplan.
#   bench/compare_network.sh [BUILD_DIR] [ROUNDS] [PRESET] [THREADS]
# The row "hoplan, no Winograd" is the same binary with HOPLAN_CONV_WINOGRAD=0.
# Before each row, bench_cpu_peak's FMA peak per thread with two threads side by side
# (GFLOP/s, printed after each run as @N): on a VM it falls to half a core's when the host
# shares one core between the vCPUs, and a 2-thread row measured then is not comparable.
set -euo pipefail
build="${1:-build/release}"
rounds="${2:-3}"
preset="${3:-hoplan-r50}"
threads="${4:-2}"
t="threads:$threads"
rows=("|BM_network_hoplan_cpu/$preset/$t/"
      "HOPLAN_CONV_WINOGRAD=0|BM_network_hoplan_cpu/$preset/$t/"
      "|BM_network_libtorch_cpu/$preset/channels_last/bn/$t/"
      "|BM_network_libtorch_cpu/$preset/nchw/bn/$t/"
      "|BM_network_libtorch_cpu/$preset/channels_last/bn_folded/$t/")
declare -A times
ratios=""
for ((r = 0; r < rounds; ++r)); do
  best_torch=""
  for row in "${rows[@]}"; do
    env_set="${row%%|*}"
    filter="${row#*|}"
    peak=$("$build/bench/bench_cpu_peak" --benchmark_filter=threads:2 --benchmark_format=csv 2>/dev/null |
           awk -F, '/^"BM_/ {printf "%.0f", $NF}')
    ms=$(env $env_set "$build/bench/bench_network" --benchmark_filter="^${filter}" --benchmark_min_time=2 \
           --benchmark_format=csv 2>/dev/null | awk -F, '/^"BM_/ {print $3}')
    times[$row]+="$ms@$peak "
    if [[ -z "$env_set" && "$filter" == BM_network_hoplan_cpu* ]]; then hoplan_ms=$ms; fi
    if [[ "$filter" == BM_network_libtorch* ]] &&
       { [[ -z "$best_torch" ]] || awk -v a="$ms" -v b="$best_torch" 'BEGIN {exit !(a < b)}'; }; then
      best_torch=$ms
    fi
  done
  ratios+="$(awk -v a="$best_torch" -v b="$hoplan_ms" 'BEGIN {printf "%.2f", a / b}') "
done
for row in "${rows[@]}"; do
  median=$(tr ' ' '\n' <<<"${times[$row]}" | grep -v '^$' | cut -d@ -f1 | sort -g | awk '{a[NR]=$1} END {print a[int((NR + 1) / 2)]}')
  label="${row#*|}"
  [[ -n "${row%%|*}" ]] && label="$label (${row%%|*})"
  printf '%-78s median %8.2f ms  (runs: %s)\n' "$label" "$median" "${times[$row]}"
done
echo "libtorch's fastest / hoplan, per round: $ratios"
echo "(@N: bench_cpu_peak's FMA GFLOP/s per thread, two threads side by side, just before the run;"
echo " one thread alone: $("$build/bench/bench_cpu_peak" --benchmark_filter=threads:1 --benchmark_format=csv 2>/dev/null |
                          awk -F, '/^"BM_/ {printf "%.0f", $NF}'))"
