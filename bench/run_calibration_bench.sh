#!/usr/bin/env bash
# Times `shearband calibrate` (fields.h5 -> law.json, every law family, CV, envelopes with
# bootstrap, the claims) on a real DEM fields file, if there is one, and on synthetic files
# of the quick scene's size and larger. Best of REPEAT runs (default 3). Target: <= 5 s for
# the quick scene's fields (issue #4).
#   bash scripts/build.sh && bash bench/run_calibration_bench.sh [REAL_FIELDS.h5]
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build=${BUILD:-$here/build}
repeat=${REPEAT:-3}
real=${1:-/work/main/runs/split_bottom_quick/fields.h5}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

best_of() {  # best wall time of $repeat runs of "$@"
  local best=""
  for _ in $(seq "$repeat"); do
    local t0 t1 dt
    t0=$(date +%s.%N)
    "$@" > "$work/log" 2>&1 || { cat "$work/log"; return 1; }
    t1=$(date +%s.%N)
    dt=$(echo "$t1 - $t0" | bc -l)
    if [ -z "$best" ] || (( $(echo "$dt < $best" | bc -l) )); then best=$dt; fi
  done
  printf "%.3f" "$best"
}

echo "| input | bins (n_r x n_z) | used | model | best of $repeat [s] |"
echo "|---|---|---|---|---|"
row() {  # name file
  local t used model grid
  t=$(best_of "$build/shearband" calibrate "$2" -o "$work/law.json")
  used=$(/usr/bin/python3 -c "import json;d=json.load(open('$work/law.json'));print(d['source']['selection']['used'])")
  model=$(/usr/bin/python3 -c "import json;d=json.load(open('$work/law.json'));print(d['model'])")
  grid=$(/usr/bin/python3 -c "import h5py;f=h5py.File('$2','r');print(f'{len(f[\"/grid/r\"])} x {len(f[\"/grid/z\"])}')")
  echo "| $1 | $grid | $used | $model | $t |"
}
if [ -f "$real" ]; then
  cp "$real" "$work/real.h5"  # read-only source: work on a copy
  row "DEM $(basename "$(dirname "$real")")" "$work/real.h5"
else
  echo "| (no real fields file at $real) | | | | |"
fi
"$build/bench/make_synthetic_fields" "$work/s38.h5" 38 17 1 --windows 16
row "synthetic, quick-scene grid, + 16 windows" "$work/s38.h5"
"$build/bench/make_synthetic_fields" "$work/s100.h5" 100 40 1
row "synthetic, 100 x 40" "$work/s100.h5"
