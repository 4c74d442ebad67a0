#!/usr/bin/env bash
# Runs hoplan's libFuzzer targets (tests/fuzz/) for SECONDS each (default 60) on their
# seed corpora, built by the `fuzz` preset (clang-14, ASan + UBSan). New inputs go to
# build/fuzz/corpus/<target> (the committed seeds stay as they are), a crash or leak to
# build/fuzz/findings/<target>/, and one line per target to build/fuzz/summary.txt:
# executions, final coverage, findings. Exit status 1 when any target found something.
#   scripts/fuzz.sh [SECONDS] [TARGET...]
# HOPLAN_FUZZ_SUMMARY=FILE writes the summary there instead (two runs side by side, one per
# core, on different targets).
# HOPLAN_FUZZ_RUNS=N instead runs N inputs per target from a fixed seed: the same inputs on
# every machine, which is what CI's smoke run uses (a search belongs in a fuzzing session,
# not in a gate that would fail at random).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(npy safetensors problem_json log_db map_gpkg cli)

cmake --preset fuzz > /dev/null
cmake --build --preset fuzz --target $(printf 'fuzz_%s ' "${targets[@]}")

if [ -n "${HOPLAN_FUZZ_RUNS:-}" ]; then
  budget=(-runs="$HOPLAN_FUZZ_RUNS" -seed=1)
  what="$HOPLAN_FUZZ_RUNS runs from seed 1"
else
  budget=(-max_total_time="$seconds")
  what="${seconds} s"
fi
out=build/fuzz
summary=${HOPLAN_FUZZ_SUMMARY:-$out/summary.txt}
: > "$summary"
status=0
for t in "${targets[@]}"; do
  mkdir -p "$out/corpus/$t" "$out/findings/$t"
  log="$out/findings/$t/log.txt"
  # The largest seed bounds the input size (the .db and .gpkg seeds are ~100 KB).
  max_len=$(find "tests/fuzz/corpus/$t" -type f -printf '%s\n' | sort -n | tail -1)
  max_len=$(( max_len > 4096 ? max_len + 4096 : 4096 ))
  set +e
  ASAN_OPTIONS=detect_leaks=1 "$out/tests/fuzz/fuzz_$t" "$out/corpus/$t" "tests/fuzz/corpus/$t" \
    "${budget[@]}" -max_len="$max_len" -timeout=20 -rss_limit_mb=2048 -print_final_stats=1 \
    -artifact_prefix="$out/findings/$t/" > "$log" 2>&1
  rc=$?
  set -e
  execs=$(grep -o 'stat::number_of_executed_units: [0-9]*' "$log" | awk '{print $2}' | tail -1 || true)
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | awk '{print $2}' || true)
  found=$(find "$out/findings/$t" -type f ! -name log.txt | wc -l)
  line="fuzz_$t: ${execs:-0} executions ($what), coverage ${cov:-?} edges, ${found} finding(s), exit ${rc}"
  echo "$line" | tee -a "$summary"
  if [ "$rc" -ne 0 ] || [ "$found" -ne 0 ]; then
    status=1
    echo "  see $log" >&2
  fi
done
exit $status
