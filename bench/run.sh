#!/usr/bin/env bash
# One command for the benchmarks of docs/benchmarks.md: installs Embree (benchmark-only), builds
# Release, generates the large scenes, runs tritrace and Embree side by side on every scene and
# writes bench/results/<date>.json and .md.   Usage: bench/run.sh [--quick]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh --bench
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build
shared=../shared
scenes=("$shared/scenes/bunny.obj" "$shared/scenes/cylinder_engine.obj" "$shared/scenes/suzanne_subdiv.obj")
repeat=5
if [[ "${1:-}" != "--quick" ]]; then
  gen=build/gen_scenes
  cmake -S "$shared/tools/gen_scenes" -B "$gen" -DCMAKE_BUILD_TYPE=Release >/dev/null
  cmake --build "$gen" >/dev/null
  mkdir -p build/scenes
  [[ -f build/scenes/soup.obj ]] || "$gen/gen_scenes" all build/scenes
  (cd build/scenes && sha256sum --quiet -c "$OLDPWD/$shared/tools/gen_scenes/SHA256SUMS")
  scenes+=(build/scenes/terrain.obj build/scenes/sphereflake.obj build/scenes/icoblob.obj build/scenes/soup.obj)
else
  repeat=3
fi
mkdir -p bench/results
stamp=$(date -u +%Y-%m-%d)
./build/bench/compare_embree --threads 1,2 --repeat "$repeat" --embree-robust --json "bench/results/$stamp.json" "${scenes[@]}"
python3 bench/report.py "bench/results/$stamp.json" > "bench/results/$stamp.md"
echo "bench: wrote bench/results/$stamp.json and .md" >&2
