#!/usr/bin/env bash
# The flow calibration's validation matrix (issue #16): calibrate every flow family on the
# calibration scene's DEM fields (shearband calibrate --flow, timed), predict the calibration
# scene and every transfer scene with each law, and print the band errors (bench/flow_matrix.py).
# Nothing is tuned on the transfer scenes: they are only predicted.
#   bash bench/run_flow_bench.sh CAL_SCENE.prm CAL_DIR [TRANSFER_SCENE.prm TRANSFER_DIR]...
# where each DIR holds the DEM's fields.h5 (shearband dem SCENE.prm -o DIR).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
bin=${BUILD:-$here/build}/shearband
cal_scene=$1 cal_dir=$2
shift 2
laws=$cal_dir/flow_laws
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
args=("cal=$cal_dir/fields.h5")
predict_all() {  # name scene dir
  for law in "$laws"/*.json; do
    m=$(basename "$law" .json)
    "$bin" predict "$2" --law "$law" -o "$3/flow_predictions/$m" --set "continuum/pressure file=$3/fields.h5" > /dev/null 2>&1 \
      && args+=("$1/$m=$3/flow_predictions/$m/prediction.h5") || echo "predict $1 $m failed"
  done
}
predict_all cal "$cal_scene" "$cal_dir"
k=0
while [ $# -ge 2 ]; do
  k=$((k + 1)); name=$(basename "$1" .prm)
  args+=("$name=$2/fields.h5")
  predict_all "$name" "$1" "$2"
  shift 2
done
/usr/bin/python3 "$here/bench/flow_matrix.py" "${args[@]}"
