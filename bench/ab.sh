#!/usr/bin/env bash
# Times two revisions of tritrace in one process, taking turns (bench/ab_driver.cpp), which is
# how a change of the traversal or the builder is measured on a machine whose speed drifts.
#   Usage: bench/ab.sh REV_A REV_B [ab_driver options] SCENE...
#   REV: a commit (anything `git rev-parse` takes) or "." for the working tree as it is,
#        uncommitted changes included. Each is built once (Release) into build/ab/.
#   Example: bench/ab.sh HEAD . --rounds 15 ../shared/scenes/bunny.obj
#            bench/ab.sh HEAD~1 HEAD --batch --threads 2 --sets diffuse build/scenes/terrain.obj
# Options after the revisions go to ab_driver (--rounds N, --threads N, --batch, --sets LIST,
# --stride K, --width W, --build-rounds N, --allow-different-hits; ab_driver --help). The shim
# and the driver always come from this working tree, so a revision qualifies if it has the
# library API they call (Bvh::build, Bvh::intersect, render/ray_sets.h, core/hash.h: commits
# from 00e95a0 on). Environment such as TT_SIMD=avx2 reaches both revisions alike, and
# TT_AB_LIGHT=sx,sy,sz moves the shadow rays' light (its offset from the scene's centre scaled
# axis by axis: -1,1,-1 mirrors it to the other side).
set -euo pipefail
shopt -s inherit_errexit
cd "$(dirname "$0")/.."
if [[ $# -lt 3 ]]; then
  echo "usage: bench/ab.sh REV_A REV_B [ab_driver options] SCENE..." >&2
  exit 2
fi
rev_a=$1 rev_b=$2
shift 2
root=$PWD
out=$root/build/ab
mkdir -p "$out"

# Builds revision $1 and prints the path of its shim (a shared object).
build_rev() {
  local rev=$1 name src
  if [[ $rev == "." ]]; then
    name=worktree src=$root
  else
    local sha
    sha=$(git rev-parse --verify --quiet "$rev^{commit}") || {
      echo "bench/ab.sh: '$rev' is not a commit" >&2
      return 2
    }
    name=${sha:0:12} src=$out/src-$name
    if [[ ! -f $src/CMakeLists.txt ]]; then
      rm -rf "$src.tmp" && mkdir -p "$src.tmp"
      git archive "$sha" | tar -x -C "$src.tmp"
      mv "$src.tmp" "$src"
    fi
  fi
  local wrap=$out/wrap-$name
  mkdir -p "$wrap"
  # The revision as a subproject (its tests, benchmarks, Python and MPI parts off), with this
  # tree's shim linked against it; for the working tree also the driver.
  cat >"$wrap/CMakeLists.txt.new" <<EOF
cmake_minimum_required(VERSION 3.21)
project(tritrace_ab LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(TT_PYTHON OFF CACHE BOOL "" FORCE)
set(TT_MPI OFF CACHE BOOL "" FORCE)
set(TT_BUILD_TESTS OFF CACHE BOOL "" FORCE)
set(TT_BUILD_BENCH OFF CACHE BOOL "" FORCE)
add_subdirectory("$src" tritrace EXCLUDE_FROM_ALL)
add_library(tritrace_ab MODULE "$root/bench/ab_shim.cpp")
target_link_libraries(tritrace_ab PRIVATE tritrace)
target_link_options(tritrace_ab PRIVATE -Wl,-Bsymbolic -Wl,--exclude-libs,ALL)
find_package(fmt REQUIRED)
find_package(CLI11 REQUIRED)
add_executable(ab_driver "$root/bench/ab_driver.cpp")
target_link_libraries(ab_driver PRIVATE CLI11::CLI11 fmt::fmt \${CMAKE_DL_LIBS})
EOF
  # Rewritten only when it changes, so that a rebuild is incremental.
  if ! cmp -s "$wrap/CMakeLists.txt.new" "$wrap/CMakeLists.txt"; then
    mv "$wrap/CMakeLists.txt.new" "$wrap/CMakeLists.txt"
  else
    rm "$wrap/CMakeLists.txt.new"
  fi
  cmake -S "$wrap" -B "$wrap/build" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
  cmake --build "$wrap/build" --target tritrace_ab ab_driver >&2
  echo "$wrap/build/libtritrace_ab.so"
}

so_a=$(build_rev "$rev_a")
so_b=$(build_rev "$rev_b")
driver=$(dirname "$so_b")/ab_driver
echo "bench/ab.sh: A = $rev_a, B = $rev_b" >&2
exec "$driver" "$so_a" "$so_b" "$@"
