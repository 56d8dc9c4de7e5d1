#!/usr/bin/env bash
# Per-ray instructions, cache misses and mispredicted jumps of one single-ray pass, tritrace
# against Embree, from valgrind's callgrind simulators (docs/benchmarks.md, "the mispredicted
# jumps"). Valgrind runs both libraries' AVX2 code. Needs valgrind and libembree-dev; takes a
# few minutes a scene.
#   Usage: bench/jump_sim.sh SCENE [diffuse|shadow]
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ $# -lt 1 || $# -gt 2 ]]; then
  echo "usage: bench/jump_sim.sh SCENE [diffuse|shadow]" >&2
  exit 2
fi
scene=$1 set=${2:-diffuse}
command -v valgrind >/dev/null || { echo "bench/jump_sim.sh: valgrind is not installed" >&2; exit 1; }
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build --target jump_sim >&2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# This CPU's L1 (48 KB, 12-way); the last level once as the 1 MB L2, once as a 32 MB L3.
run() { # lib llbytes tag
  valgrind --tool=callgrind --cache-sim=yes --branch-sim=yes --D1=49152,12,64 --I1=32768,8,64 \
    --LL="$2",16,64 --collect-atstart=no '--toggle-collect=*trace_pass*' \
    --callgrind-out-file="$tmp/$1.$3.out" build/bench/jump_sim "$scene" "$1" "$set" \
    >"$tmp/$1.$3.log" 2>&1
}
for lib in tritrace embree; do
  run $lib 1048576 l2 &
  run $lib 33554432 l3 &
  wait
done
/usr/bin/python3 - "$tmp" "$set" <<'PY'
import re, sys
tmp, set_ = sys.argv[1], sys.argv[2]
def totals(path):
    ev = summ = None
    for line in open(path):
        if line.startswith('events:'): ev = line.split()[1:]
        if line.startswith('summary:'): summ = [int(x) for x in line.split()[1:]]
    return dict(zip(ev, summ))
def rays(path):
    m = re.search(r'rays (\d+) hits', open(path).read())
    return int(m.group(1))
print(f'per ray, {set_} rays | tritrace | embree')
print('---|---:|---:')
rows = [('instructions', 'l2', 'Ir'), ('data reads', 'l2', 'Dr'), ('L1 misses (48 KB)', 'l2', 'D1mr'),
        ('misses of a 1 MB cache', 'l2', 'DLmr'), ('misses of a 32 MB cache', 'l3', 'DLmr'),
        ('conditional jumps', 'l2', 'Bc'), ('mispredicted (callgrind)', 'l2', 'Bcm')]
for name, tag, ev in rows:
    vals = []
    for lib in ('tritrace', 'embree'):
        n = rays(f'{tmp}/{lib}.{tag}.log')
        vals.append(totals(f'{tmp}/{lib}.{tag}.out').get(ev, 0) / n)
    print(f'{name} | {vals[0]:.1f} | {vals[1]:.1f}')
PY
