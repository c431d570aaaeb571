#!/usr/bin/env bash
# Two threads against one on any scene, resumed from a checkpoint, with the machine's own
# ceiling: two independent 1-thread runs at once, pinned to CPU 0 and CPU 1.
#   bash bench/run_thread_scaling.sh SCENE.prm CHECKPOINT_DIR END_TIME [REPEAT=3] [SHEARBAND_ARGS...]
# CHECKPOINT_DIR holds a checkpoint.h5 of SCENE (e.g. a run's directory); each run resumes a copy
# of it and shears until END_TIME (s of shear, beyond the checkpoint's time), snapshots and
# checkpoints off. SHEARBAND_ARGS (e.g. --set "dem/time step=3e-5") must repeat what the run
# that wrote the checkpoint set, since --resume refuses other physics; averaging stays as the
# checkpoint's run had it. Per round: 1 thread, 2 threads adaptive, 2 threads fixed; then the
# pinned pair. Prints the rates, the ratios per round (median (lowest-highest)) and the
# per-thread breakdown of the last runs (dem_summary.json), and the cache-line round trip between
# CPU 0 and CPU 1 before and after (bench/core_round_trip.cc): on the project VM it moves between
# about 85 and 350 ns for minutes at a time, and the 2-thread ratio with it.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
bin=${BUILD:-$here/build}/shearband
scene=$1 src=$2 end=$3 repeat=${4:-3}
extra=("${@:5}")
work=${WORK:-$here/build/bench/thread_scaling}
source "$here/bench/rates.sh"
[ -f "$src/checkpoint.h5" ] || { echo "no $src/checkpoint.h5" >&2; exit 2; }
mkdir -p "$work"

one_run() {  # name threads balance [cpu]
  local d=$work/$1
  rm -rf "$d"; mkdir -p "$d"; cp "$src/checkpoint.h5" "$d/"
  local cmd=("$bin" dem "$scene" -o "$d" --resume --threads "$2" --set "dem/load balance=$3"
    --set "dem/end time=$end" --set "dem/snapshot interval=0" --set "dem/vtu interval=0"
    --set "dem/checkpoint interval=0" "${extra[@]}")
  if [ -n "${4:-}" ] && command -v taskset >/dev/null; then taskset -c "$4" "${cmd[@]}"; else "${cmd[@]}"; fi \
    > "$d.log" 2>&1 || { echo "$1 failed: $(tail -1 "$d.log")" >&2; return 1; }
}

round_trip() {
  local rt=${BUILD:-$here/build}/bench/core_round_trip
  if [ -x "$rt" ]; then "$rt" 0 1 2>/dev/null || echo "unknown"; else echo "not built"; fi
}
rt_before=$(round_trip)
t1=(); t2a=(); t2f=()
for k in $(seq "$repeat"); do
  one_run t1 1 fixed; t1+=("$(rate_of "$work/t1.log")")
  one_run t2a 2 adaptive; t2a+=("$(rate_of "$work/t2a.log")")
  one_run t2f 2 fixed; t2f+=("$(rate_of "$work/t2f.log")")
done
one_run pa 1 fixed 0 & first=$!
one_run pb 1 fixed 1
wait "$first"
pa=$(rate_of "$work/pa.log"); pb=$(rate_of "$work/pb.log")
best1=$(best_of "${t1[@]}")
ratio() { awk -v a="$1" -v b="$2" 'BEGIN {printf "%.2f", a / b}'; }
n=$(sed -n 's/.* \([0-9]*\) mobile.*/\1/p' "$work/t1.log" | head -1)
echo "$scene, $n mobile particles, resumed to $end s; $repeat rounds"
echo "cache-line round trip CPU 0 <-> CPU 1: $rt_before ns before, $(round_trip) ns after"
echo
echo "| run | particle-steps/s (best) | ratio per round against 1 thread |"
echo "|---|---|---|"
echo "| 1 thread | $best1 | 1 |"
echo "| 2 threads, adaptive | $(best_of "${t2a[@]}") | $(per_round "${t2a[*]}" "${t1[*]}") |"
echo "| 2 threads, fixed | $(best_of "${t2f[@]}") | $(per_round "${t2f[*]}" "${t1[*]}") |"
echo "| 2 independent 1-thread runs at once (ceiling): CPU 0 + CPU 1 | $pa + $pb | $(ratio "$(awk -v a="$pa" -v b="$pb" 'BEGIN {print a + b}')" "$best1") (of the best 1-thread) |"
echo
echo "| run | wall [s] | list rebuilds [s] | integrate [s] | pair [s] | wait [s] | remote [s] |"
echo "|---|---|---|---|---|---|---|"
for run in t1 t2a t2f pa; do
  /usr/bin/python3 - "$work/$run/dem_summary.json" "$run" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
col = lambda k: " / ".join("%.3f" % v for v in s.get(k + "_seconds_per_thread", [float("nan")]))
print("| %s | %.3f | %.3f | %s | %s | %s | %s |" % (sys.argv[2], s["wall_seconds_this_run"], s["list_build_seconds"],
      col("integrate"), col("pair_force"), col("wait"), col("remote")))
PY
done
