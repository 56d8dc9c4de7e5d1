#!/usr/bin/env bash
# Runs every libFuzzer target for SECONDS each (default 60) from the seed corpus in
# tests/fuzz/corpus/<target>. Crashing inputs land in build-fuzz/artifacts/; a crash makes the
# script fail. Commit a crashing input as a regression test (tests/io/loader_test.cpp) once fixed.
# Usage: tools/fuzz.sh [SECONDS]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DTT_FUZZ=ON \
  -DTT_SANITIZE=address,undefined,fuzzer-no-link -DTT_BUILD_TESTS=OFF -DTT_BUILD_BENCH=OFF \
  -DTT_PYTHON=OFF -DTT_MPI=OFF >/dev/null
cmake --build build-fuzz --target fuzz_obj fuzz_ply fuzz_rays fuzz_scene fuzz_bvh
mkdir -p build-fuzz/artifacts
for target in obj ply rays scene bvh; do
  work=build-fuzz/corpus/$target
  mkdir -p "$work"
  echo "fuzz: $target for ${seconds}s" >&2
  ./build-fuzz/tests/fuzz/fuzz_$target -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
    -max_len=65536 -artifact_prefix=build-fuzz/artifacts/$target- -print_final_stats=1 \
    "$work" "tests/fuzz/corpus/$target" 2>&1 | tail -n 3
done
