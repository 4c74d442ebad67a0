#!/usr/bin/env bash
# hoplan's CPU forward against libtorch's, each benchmark in its own process (their
# thread pools never meet), alternating for a few rounds: medians per row, and per round
# the ratio of libtorch's fastest variant to hoplan.
#   bench/compare_network.sh [BUILD_DIR] [ROUNDS] [PRESET] [THREADS]
# The row "hoplan, no Winograd" is the same binary with HOPLAN_CONV_WINOGRAD=0.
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
    ms=$(env $env_set "$build/bench/bench_network" --benchmark_filter="^${filter}" --benchmark_min_time=2 \
           --benchmark_format=csv 2>/dev/null | awk -F, '/^"BM_/ {print $3}')
    times[$row]+="$ms "
    if [[ -z "$env_set" && "$filter" == BM_network_hoplan_cpu* ]]; then hoplan_ms=$ms; fi
    if [[ "$filter" == BM_network_libtorch* ]] &&
       { [[ -z "$best_torch" ]] || awk -v a="$ms" -v b="$best_torch" 'BEGIN {exit !(a < b)}'; }; then
      best_torch=$ms
    fi
  done
  ratios+="$(awk -v a="$best_torch" -v b="$hoplan_ms" 'BEGIN {printf "%.2f", a / b}') "
done
for row in "${rows[@]}"; do
  median=$(tr ' ' '\n' <<<"${times[$row]}" | grep -v '^$' | sort -g | awk '{a[NR]=$1} END {print a[int((NR + 1) / 2)]}')
  label="${row#*|}"
  [[ -n "${row%%|*}" ]] && label="$label (${row%%|*})"
  printf '%-78s median %8.2f ms  (runs: %s)\n' "$label" "$median" "${times[$row]}"
done
echo "libtorch's fastest / hoplan, per round: $ratios"
