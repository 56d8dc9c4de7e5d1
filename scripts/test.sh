#!/usr/bin/env bash
# The whole test suite: installs what is missing, checks formatting, then
#   1. g++ Release (warnings are errors): every test, the Python module's pytest suite included,
#      on the fastest SIMD path this CPU has;
#   2. the same binaries forced onto the portable scalar path (TT_SIMD=scalar), as on a CPU
#      without AVX, and capped at AVX2 (TT_SIMD=avx2), as on one without AVX-512 (a path this
#      CPU lacks falls back to the fastest it has);
#   3. clang++ Debug with assertions, AddressSanitizer and UndefinedBehaviorSanitizer;
#   4. the concurrency test under ThreadSanitizer;
#   5. every libFuzzer target for a short, bounded time (tools/fuzz.sh; longer runs by hand).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
jobs=$(nproc)

# 0. formatting (.clang-format), before spending time on builds
if git rev-parse --is-inside-work-tree >/dev/null 2>&1; then
  git ls-files '*.cpp' '*.h' | xargs clang-format --dry-run -Werror
else
  find include src tests bench -name '*.cpp' -o -name '*.h' | xargs clang-format --dry-run -Werror
fi

cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DTT_WERROR=ON
cmake --build build
ctest --test-dir build --output-on-failure -j"$jobs"
TT_SIMD=scalar ctest --test-dir build --output-on-failure -j"$jobs"
TT_SIMD=avx2 ctest --test-dir build --output-on-failure -j"$jobs"

CXX=clang++ cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=Debug -DTT_WERROR=ON \
  -DTT_SANITIZE=address,undefined -DTT_BUILD_BENCH=OFF -DTT_PYTHON=OFF -DTT_MPI=OFF
cmake --build build-asan
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 \
  ctest --test-dir build-asan --output-on-failure -j"$jobs"

CXX=clang++ cmake -S . -B build-tsan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DTT_SANITIZE=thread \
  -DTT_BUILD_BENCH=OFF -DTT_PYTHON=OFF -DTT_MPI=OFF
cmake --build build-tsan --target robustness_test
TSAN_OPTIONS=halt_on_error=1 build-tsan/tests/robustness_test --gtest_filter='Concurrency*'

tools/fuzz.sh "${TT_FUZZ_SECONDS:-18}"

# Every step above stops the script on failure, so reaching here means all of it passed.
count() { ctest --test-dir "$1" -N | awk '/Total Tests:/ {print $3}'; }
release=$(count build) asan=$(count build-asan)
echo "test.sh: release, scalar-forced and AVX2-capped suites of ${release} tests (pytest is one), sanitizer suite of ${asan}, TSan and fuzzing done"
echo "$((3 * release + asan + 1)) passed, 0 failed"
