#!/usr/bin/env bash
# One command for the benchmarks of docs/benchmarks.md: installs Embree (benchmark-only), builds
# Release, generates the large scenes, runs tritrace and Embree side by side on every scene and
# writes bench/results/<date>.json and .md, with both libraries' watertightness counts.
#   Usage: bench/run.sh [--quick] [--isa avx2]
#   --quick     only the three scenes of ../shared/scenes
#   --isa avx2  tritrace's AVX2 path against Embree's AVX2 code (as on a CPU without AVX-512);
#               writes bench/results/<date>-avx2.json and .md
set -euo pipefail
cd "$(dirname "$0")/.."
quick=0
isa=()
suffix=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --quick) quick=1 ;;
    --isa)
      [[ "${2:-}" == "avx2" ]] || { echo "bench/run.sh: --isa takes avx2" >&2; exit 2; }
      isa=(--isa avx2); suffix="-avx2"; shift ;;
    *) echo "bench/run.sh: unknown option '$1' (usage: bench/run.sh [--quick] [--isa avx2])" >&2; exit 2 ;;
  esac
  shift
done
scripts/install-deps.sh --bench
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build
shared=../shared
scenes=("$shared/scenes/bunny.obj" "$shared/scenes/cylinder_engine.obj" "$shared/scenes/suzanne_subdiv.obj")
repeat=11
if [[ $quick == 0 ]]; then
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
out="bench/results/$stamp$suffix"
./build/bench/compare_embree --threads 1,2 --repeat "$repeat" --embree-robust "${isa[@]}" --json "$out.json" "${scenes[@]}"
python3 bench/report.py "$out.json" > "$out.md"
# Both libraries' leaks through shared edges and vertices (fails if tritrace leaks).
{ printf '\n### Watertightness (`compare_embree --leaks`): rays that find no triangle\n\n'
  ./build/bench/compare_embree --leaks "${isa[@]}"; } >> "$out.md"
echo "bench: wrote $out.json and .md" >&2
