#!/usr/bin/env bash
# The README's first command: install, build (release), then the main job on the
# built-in default: the GL device report and the demo scene's raster as a PNG.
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
