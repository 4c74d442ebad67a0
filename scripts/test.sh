#!/usr/bin/env bash
# The README's second command (and CI's, through .ci/run): the whole test suite.
# Builds and runs it in release, then again under ASan + UBSan (skip that with
# --quick). The GL tests fail, never skip, when no GL context opens.
set -euo pipefail
cd "$(dirname "$0")/.."
quick=0
[ "${1:-}" = "--quick" ] && quick=1
export LP_NUM_THREADS="${LP_NUM_THREADS:-2}"  # llvmpipe threads; CI has 2 cores

scripts/install-deps.sh

run_suite() {
  local preset=$1
  echo "== [$preset] configure and build"
  cmake --preset "$preset" > /dev/null
  cmake --build --preset "$preset"
  echo "== [$preset] tests"
  ctest --preset "$preset"
  # Show where the GL tests ran: the shared test context prints one line per binary.
  local log="build/$preset/Testing/Temporary/LastTest.log"
  if ! grep -h "\[ GL       \]" "$log" | sort | uniq -c; then
    echo "== [$preset] error: no GL test reported a GL context" >&2
    return 1
  fi
}

run_suite release
[ $quick -eq 1 ] || run_suite asan
if [ $quick -eq 0 ]; then
  # A short smoke run of every libFuzzer target on its seed corpus, the same inputs on
  # every machine (a fixed seed and count; docs/reliability.md).
  echo "== [fuzz] build and smoke run"
  HOPLAN_FUZZ_RUNS="${HOPLAN_FUZZ_RUNS:-400}" scripts/fuzz.sh
fi
echo "== all tests passed"
