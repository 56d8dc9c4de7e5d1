#!/usr/bin/env bash
# Installs the Debian 12 packages tritrace needs to build and test, when any is missing.
# Idempotent: does nothing (and needs no network) when everything is already installed.
# Usage: scripts/install-deps.sh [--bench]   (--bench adds Embree and Blender, for the benchmarks only)
set -euo pipefail
packages=(git cmake ninja-build g++ clang clang-format libclang-rt-14-dev llvm-14 libtbb-dev libfmt-dev libcli11-dev libstb-dev
          nlohmann-json3-dev libgtest-dev libgmock-dev libbenchmark-dev
          python3 python3-dev python3-numpy python3-pytest pybind11-dev libopenexr-dev libtinygltf-dev
          libopenmpi-dev openmpi-bin)
if [[ "${1:-}" == "--bench" ]]; then
  packages+=(libembree-dev linux-perf blender)
fi
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "install-deps: installing ${missing[*]}" >&2
  sudo=""
  [[ $(id -u) -ne 0 ]] && sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
