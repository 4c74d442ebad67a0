#!/usr/bin/env bash
# Installs every Debian 12 package hoplan's build, tests and benchmarks need.
# Idempotent: installs only what is missing. Works as root or through sudo.
# Nothing is downloaded from anywhere but the Debian archive.
set -euo pipefail

packages=(
  # toolchain
  build-essential cmake pkg-config
  # headless GL: EGL (glvnd + Mesa), llvmpipe, OSMesa, GL headers, shader validator
  libegl-dev libegl1 libegl-mesa0 libgl-dev libgl1-mesa-dri libosmesa6 libosmesa6-dev glslang-tools
  # libraries
  libeigen3-dev libpng-dev libcli11-dev nlohmann-json3-dev coinor-libipopt-dev
  # nuPlan data: SQLite logs, GeoPackage maps reprojected WGS84 -> UTM with PROJ
  libsqlite3-dev libproj-dev proj-data
  # tests and benchmarks (peers: OpenCV imgproc for the raster, libtorch for the collision map)
  libgtest-dev libgmock-dev libbenchmark-dev libopencv-imgproc-dev
  # training (hoplan-train): libtorch, zlib for the cache's records, Gloo's headers for
  # data-parallel training; PyTorch's Python API as the training step's benchmark peer
  libtorch-dev zlib1g-dev libgloo-dev python3-torch
  # fuzzing (scripts/fuzz.sh, the `fuzz` preset): clang and its libFuzzer runtime
  clang-14 libclang-rt-14-dev
  # the Python module (python/) and its tests: pybind11, Debian's python3 with numpy and pytest
  pybind11-dev python3-dev python3-numpy python3-pytest
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

if [ "$(id -u)" -eq 0 ]; then
  as_root=()
elif command -v sudo >/dev/null 2>&1; then
  as_root=(sudo)
else
  echo "install-deps: need root or sudo to install: ${missing[*]}" >&2
  exit 1
fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
"${as_root[@]}" apt-get update -q
"${as_root[@]}" apt-get install -y -q --no-install-recommends "${missing[@]}"
