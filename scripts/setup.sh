#!/usr/bin/env bash
# Fresh Debian 12 -> built tritrace -> out/bunny.png rendered from the bundled example.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build
mkdir -p out
./build/tritrace render examples/cornell/cornell.json -o out/cornell.png --width 400 --height 400 --spp 64
./build/tritrace render examples/bunny.obj -o out/bunny.png --width 800 --height 600 --spp 16
echo "setup: wrote out/cornell.png and out/bunny.png" >&2
