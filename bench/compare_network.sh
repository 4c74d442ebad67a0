#!/usr/bin/env bash
# hoplan's CPU forward against libtorch's, each benchmark in its own process (their
# thread pools never meet), alternating for a few rounds: medians per row.
#   bench/compare_network.sh [BUILD_DIR] [ROUNDS] [PRESET]
set -euo pipefail
build="${1:-build/release}"
rounds="${2:-3}"
preset="${3:-hoplan-r50}"
rows=("BM_network_hoplan_cpu/$preset/"
      "BM_network_libtorch_cpu/$preset/channels_last/bn/"
      "BM_network_libtorch_cpu/$preset/nchw/bn/"
      "BM_network_libtorch_cpu/$preset/channels_last/bn_folded/")
declare -A times
for ((r = 0; r < rounds; ++r)); do
  for row in "${rows[@]}"; do
    t=$("$build/bench/bench_network" --benchmark_filter="^${row}" --benchmark_min_time=2 --benchmark_format=csv 2>/dev/null |
        awk -F, '/^"BM_/ {print $3}')
    times[$row]+="$t "
  done
done
for row in "${rows[@]}"; do
  median=$(tr ' ' '\n' <<<"${times[$row]}" | grep -v '^$' | sort -g | awk '{a[NR]=$1} END {print a[int((NR + 1) / 2)]}')
  printf '%-60s median %8.2f ms  (runs: %s)\n' "$row" "$median" "${times[$row]}"
done
