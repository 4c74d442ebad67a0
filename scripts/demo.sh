#!/usr/bin/env bash
# The README's first command: install, build (release), then the main job on the
# built-in default: the GL device report, the demo scene's raster and solve, and the
# synthetic scenario world (14 scenario types as nuPlan logs + map, one rendered), and
# the hoplan planner (the shipped model) driving three of them in closed loop, reported.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
cmake --preset release
cmake --build --preset release
echo
echo "== hoplan info: the headless GL paths on this machine"
build/release/hoplan info || echo "(no GL context: hoplan runs its CPU kernels)"
echo
echo "== hoplan demo: the built-in demo scene, rasterized"
build/release/hoplan demo --out hoplan-demo.png --npy hoplan-demo.npy --solve-png hoplan-demo-solve.png
echo
echo "== hoplan synth: the built-in synthetic world, one scenario of each of the 14 Val14 types"
build/release/hoplan synth --types all --per-type 1 --seed 0 --out hoplan-demo-suite --overwrite
build/release/hoplan scenarios hoplan-demo-suite
echo
echo "== hoplan render: a scenario's raster at its tag, with the expert's next 8 s"
build/release/hoplan render hoplan-demo-suite --type starting_left_turn --iteration 30 --expert-future --out hoplan-demo-scene.png
echo
echo "== hoplan simulate --planner hoplan: the shipped model drives three of them in closed loop"
rm -rf hoplan-demo-run
build/release/hoplan simulate --planner hoplan --scenarios hoplan-demo-suite --out hoplan-demo-run --challenge cls-nr \
  --types following_lane_with_lead,starting_left_turn,stopping_with_lead --step-pictures 5
build/release/hoplan report hoplan-demo-run --playbacks 3
