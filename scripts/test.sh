#!/usr/bin/env bash
# The whole test suite: installs what is missing, builds (Release), runs every ctest test.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DTT_WERROR=ON
cmake --build build
ctest --test-dir build --output-on-failure -j2
