#!/usr/bin/env bash
# Continuum speed against error (bench/README.md): shearband predict on the seed geometry
# (inputs/split_bottom_quick.prm: R_i, R_s, R_o = 14.7, 85, 110 mm, H = 36 mm, lithostatic p)
# with one law (bench/continuum/law.json), over degrees, uniform refinements and Kelly cycles,
# one run at a time on one core; errors against the finest run. Usage:
#   bash scripts/build.sh && bash bench/run_continuum_bench.sh [OUT_DIR]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/.." && pwd)"
bin="${SHEARBAND:-$root/build/shearband}"
out="${1:-$root/runs/bench_continuum}"
scene="$root/inputs/split_bottom_quick.prm"
law="$here/continuum/law.json"
mkdir -p "$out"
run() {  # name, then --set arguments
  local name="$1"; shift
  local t0 t1
  t0=$(date +%s.%N)
  OMP_NUM_THREADS=1 "$bin" predict "$scene" --law "$law" -o "$out/$name" "$@" > "$out/$name.log"
  t1=$(date +%s.%N)
  echo "$name $(echo "$t1 - $t0" | bc)" >> "$out/times.txt"
}
: > "$out/times.txt"
# The reference: Q2, 4 uniform refinements, then 6 Kelly cycles (finest cells at the slit
# 1/4096 of the coarse size): finer everywhere than every run of the table.
run reference --set continuum/degree=2 --set continuum/refinements=4 --set continuum/adaptive\ cycles=6
run q2_r6 --set continuum/degree=2 --set continuum/refinements=6
for degree in 1 2; do
  for ref in 1 2 3 4 5; do
    run "q${degree}_r${ref}" --set continuum/degree=$degree --set continuum/refinements=$ref
  done
done
for cycles in 2 4 6; do
  run "q2_r2_kelly${cycles}" --set continuum/degree=2 --set continuum/refinements=2 \
      --set continuum/adaptive\ cycles=$cycles
done
/usr/bin/python3 "$here/continuum/table.py" "$out"
