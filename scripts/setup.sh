#!/usr/bin/env bash
# Fresh Debian 12 -> built tritrace -> out/bunny.png rendered from the bundled example.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build
mkdir -p out
./build/tritrace render examples/bunny.obj -o out/bunny.png --width 800 --height 600
echo "setup: wrote out/bunny.png" >&2
