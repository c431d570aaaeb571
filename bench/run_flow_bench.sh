#!/usr/bin/env bash
# The flow calibration's validation matrix (issue #16): calibrate every flow family on the
# calibration scene's DEM fields (shearband calibrate --flow, timed) into CAL_DIR/laws/,
# predict the calibration scene and every transfer scene with each law into DIR/predictions/
# (and on the mesh refined once less, DIR/predictions/LAW/coarser/, the mesh check), compare
# each DIR, and print the matrix from the summaries (bench/flow_matrix.py). The same layout
# and measures as shearband run; nothing is tuned on the transfer scenes: they are only predicted.
#   bash bench/run_flow_bench.sh CAL_SCENE.prm CAL_DIR [TRANSFER_SCENE.prm TRANSFER_DIR]...
# where each DIR holds the DEM's fields.h5 (shearband dem SCENE.prm -o DIR).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
bin=${BUILD:-$here/build}/shearband
cal_scene=$1 cal_dir=$2
shift 2
laws=$cal_dir/laws
mkdir -p "$laws"
echo "| family | status | free parameters | flow rms | flow aic | FE solves | wall [s] |"
echo "|---|---|---|---|---|---|---|"
for m in stretched_exponential mu_of_I power_law nonlocal_fluidity; do
  t0=$(date +%s.%N)
  if "$bin" calibrate "$cal_dir/fields.h5" --scene "$cal_scene" --flow --model "$m" -o "$laws/$m.json" > "$laws/$m.log" 2>&1; then
    t1=$(date +%s.%N)
    /usr/bin/python3 - "$laws/$m.json" "$(echo "$t1 - $t0" | bc -l)" <<'PY'
import json, sys
j = json.load(open(sys.argv[1])); f = j["fit"]
free = ", ".join(f"{k} {j['parameters'][k]:.4g} [{j['uncertainty'][k]['ci95'][0]:.3g}, {j['uncertainty'][k]['ci95'][1]:.3g}]" for k in f["free_parameters"])
print(f"| {j['model']} | ok | {free} | {f['rmse']:.4f} | {f['aic']:.1f} | {f['fe_solves']} | {float(sys.argv[2]):.1f} |")
PY
  else
    echo "| $m | $(tail -n 1 "$laws/$m.log" | sed 's/.*: entry/entry/' | cut -c1-160) | | | | | |"
    rm -f "$laws/$m.json"
  fi
done
echo
predict_all() {  # scene dir
  local r
  r=$("$bin" params "$1" | awk '/^subsection continuum/{c=1} c && /set refinements/ && !done {print $4; done=1}')
  for law in "$laws"/*.json; do
    m=$(basename "$law" .json)
    out=$2/predictions/$m
    "$bin" predict "$1" --law "$law" -o "$out" --set "continuum/pressure file=$2/fields.h5" > /dev/null 2>&1 \
      || { echo "predict $1 $m failed"; continue; }
    [ "$r" -ge 1 ] && "$bin" predict "$1" --law "$law" -o "$out/coarser" --set "continuum/pressure file=$2/fields.h5" \
      --set "continuum/refinements=$((r - 1))" > /dev/null 2>&1 || echo "predict $1 $m on the coarser mesh failed"
  done
  "$bin" compare "$2" > /dev/null 2>&1 || echo "compare $2 failed"
}
predict_all "$cal_scene" "$cal_dir"
args=("$(basename "$cal_scene" .prm)=$cal_dir")
while [ $# -ge 2 ]; do
  predict_all "$1" "$2"
  args+=("$(basename "$1" .prm)=$2")
  shift 2
done
/usr/bin/python3 "$here/bench/flow_matrix.py" "${args[@]}"
