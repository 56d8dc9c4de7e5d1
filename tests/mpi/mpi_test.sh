#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# 2-rank mpirun on localhost: render and trace must write exactly the bytes a single process
# writes, and a rank that cannot load the scene must stop the job with a non-zero exit.
# Usage: tests/mpi/mpi_test.sh TRITRACE MPIRUN SOURCE_DIR WORK_DIR
set -euo pipefail
cli=$1 mpirun=$2 src=$3 work=$4
rm -rf "$work" && mkdir -p "$work"
flags=(--oversubscribe)
[[ $(id -u) -eq 0 ]] && flags+=(--allow-run-as-root)
run2() { "$mpirun" "${flags[@]}" -np 2 "$cli" "$@"; }

# render: the Cornell box with AOVs; the image is assembled from tiles rendered on both ranks
args=(render "$src/examples/cornell/cornell.json" --width 72 --height 56 --spp 6 --aov albedo,depth -q)
"$cli" "${args[@]}" -o "$work/one.pfm" --threads 2 >/dev/null
run2 "${args[@]}" -o "$work/two.pfm" --threads 1 >"$work/two.json"
cmp "$work/one.pfm" "$work/two.pfm"
cmp "$work/one.albedo.pfm" "$work/two.albedo.pfm"
cmp "$work/one.depth.pfm" "$work/two.depth.pfm"
grep -q '"ranks":2' "$work/two.json"

# trace: more rays than one chunk, so both ranks get some
"$cli" rays "$src/examples/bunny.obj" -o "$work/r.rays" --kind diffuse --width 400 --height 400 >/dev/null
"$cli" trace "$src/examples/bunny.obj" "$work/r.rays" -o "$work/one.hits" >/dev/null
run2 trace "$src/examples/bunny.obj" "$work/r.rays" -o "$work/two.hits" --threads 1 >/dev/null
cmp "$work/one.hits" "$work/two.hits"
"$cli" trace "$src/examples/bunny.obj" "$work/r.rays" -o "$work/one_occ.hits" --occlusion >/dev/null
run2 trace "$src/examples/bunny.obj" "$work/r.rays" -o "$work/two_occ.hits" --occlusion --threads 1 >/dev/null
cmp "$work/one_occ.hits" "$work/two_occ.hits"

# a scene no rank can load: a clear message, a non-zero exit, no output
if run2 render "$work/missing.obj" -o "$work/never.png" -q >"$work/fail.out" 2>"$work/fail.err"; then
  echo "mpi_test: a job with an unloadable scene succeeded" >&2; exit 1
fi
grep -q "could not set up the job" "$work/fail.err"
[[ ! -e "$work/never.png" ]]

# an output rank 0 could not create: refused before any work, for render and for trace
if run2 trace "$src/examples/bunny.obj" "$work/r.rays" -o "$work/no/dir/x.hits" 2>"$work/dir.err"; then
  echo "mpi_test: a trace into a missing directory succeeded" >&2; exit 1
fi
grep -q "is not a directory" "$work/dir.err"
if run2 render "$src/examples/cornell/cornell.json" -o "$work/x.jpg" -q 2>"$work/ext.err"; then
  echo "mpi_test: a render to an unknown image format succeeded" >&2; exit 1
fi
grep -q "unknown image format" "$work/ext.err"

# --time is refused under MPI (the image would depend on timing)
if run2 render "$src/examples/cornell/cornell.json" -o "$work/t.png" --time 1 -q 2>"$work/time.err"; then
  echo "mpi_test: --time was accepted under MPI" >&2; exit 1
fi
grep -q -- "--time is not supported under MPI" "$work/time.err"
echo "mpi_test: passed"
