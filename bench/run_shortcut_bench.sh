#!/usr/bin/env bash
# The modelling shortcuts of the ring scenes, measured (issue #19): the rotation rate, the time
# step and the settling of a fast run against a reference run of the same scene, compared field by
# field and on the band within their standard errors (bench/shortcut_compare.py).
#   bash bench/run_shortcut_bench.sh [SCENE.prm] [WORK_DIR]
# SCENE defaults to inputs/split_bottom_quick.prm, WORK_DIR to build/bench/shortcuts. Runs, each
# with 2 threads, one after the other (VARIANTS="ref f02 ..." picks some):
#   ref       the seed's f_o = 0.01 /s, time step t_c/50, settle energy fraction 1e-4;
#   replica   ref with another dem/seed (another packing): the spread between two realizations,
#             which the block standard errors of one run do not hold (a resting packing keeps its
#             structure, so its blocks agree to within much less than two packings do);
#   replica2  a third packing: with ref and replica, the spread of the band means between
#             realizations (the firmer measure; the row test against one replica calls two
#             realizations different too often);
#   f02, f04  f_o = 0.02 and 0.04 /s;
#   dt25      f_o = 0.01 /s, time step t_c/25;
#   f04_dt25  f_o = 0.04 /s and t_c/25;
#   all       f04_dt25 with settling ended at 1e-3 instead of 1e-4 of m g d per particle: every
#             shortcut at once, the candidate fast scene;
#   tc50:N, tc25:N  f_o = 0.01 /s at t_c/50 or t_c/25 with dem/seed N (runs tc50_sN and
#             tc25_sN): realizations of both time steps, the t_c/25 ones pooled against the
#             t_c/50 ones (Welch); VARIANTS=" " only compares what WORK_DIR holds.
# SHORTCUT_SET="PATH=VALUE" adds one --set to every run (e.g. "dem/overlap limit=0.25": a guard,
# not physics, so a run that a rare pinch would stop can go on).
# Every time of the scene (end, averaging start, snapshot, sample, block, window and checkpoint
# intervals) is scaled by f_scene / f_o from the scene's own values at its own rotation rate
# f_scene, so each run turns the ring by the same angle and averages over the same strain, with
# the same number of snapshots, samples and blocks. The runs at t_c/50 other than ref take
# another dem/seed than ref and replica (the runs at t_c/25 settle to other packings anyway), so
# that no run shares the reference's packing. Prints each run's wall time and then the comparison tables.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
bin=${BUILD:-$here/build}/shearband
scene=${1:-$here/inputs/split_bottom_quick.prm}
work=${2:-$here/build/bench/shortcuts}
variants=${VARIANTS:-"ref replica replica2 f02 f04 dt25 f04_dt25 all"}
mkdir -p "$work"

# The scene's values, as shearband reads them (defaults included), read once.
params=$("$bin" params "$scene")
param() { awk -v sec="$1" -v key="$2" '
  /^subsection / {path = path "/" $2; next}
  /^end/ {sub(/\/[^\/]*$/, "", path); next}
  $1 == "set" {
    line = $0; sub(/^ *set +/, "", line); split(line, kv, " *= *"); v = kv[2]; sub(/ *#.*/, "", v)
    if (path == "/" sec && kv[1] == key && !found) {print v; found = 1}
  }' <<<"$params"; }
f0=$(param drive "rotation rate")
end0=$(param dem "end time")
start0=$(param averaging "start time")
snap0=$(param dem "snapshot interval")
block0=$(param averaging "block interval")
window0=$(param averaging "window interval")
sample0=$(param averaging "sample interval")
ckpt0=$(param dem "checkpoint interval")
# t_c of two mean particles, as the engine derives it (`params` prints it).
tc=$(awk '/^#   contact duration t_c = / {print $6}' <<<"$params")
[ -n "$tc" ] || { echo "no t_c in the output of shearband params" >&2; exit 2; }
echo "scene $scene: f_o $f0 /s, end $end0 s, averaging from $start0 s, t_c $tc s"

run_variant() {  # name f_o time-step-divisor settle-fraction [seed]
  local name=$1 f=$2 div=$3 settle=$4 seed=${5:-} s
  s=$(awk -v f0="$f0" -v f="$f" 'BEGIN {printf "%.10g", f0 / f}')
  scaled() { awk -v v="$1" -v s="$s" 'BEGIN {printf "%.10g", v * s}'; }
  local out=$work/$name t0 t1
  rm -rf "$out"
  t0=$(date +%s.%N)
  "$bin" dem "$scene" -o "$out" --threads 2 --quiet \
    --set "drive/rotation rate=$f" \
    --set "dem/time step=$(awk -v tc="$tc" -v d="$div" 'BEGIN {printf "%.6e", tc / d}')" \
    --set "particles/settle energy fraction=$settle" \
    --set "dem/end time=$(scaled "$end0")" \
    --set "averaging/start time=$(scaled "$start0")" \
    --set "dem/snapshot interval=$(scaled "$snap0")" \
    --set "averaging/block interval=$(scaled "$block0")" \
    --set "averaging/window interval=$(scaled "$window0")" \
    --set "averaging/sample interval=$(scaled "$sample0")" \
    --set "dem/checkpoint interval=$(scaled "$ckpt0")" \
    --set "dem/vtu interval=0" ${seed:+--set "dem/seed=$seed"} \
    ${SHORTCUT_SET:+--set "$SHORTCUT_SET"} > "$out.log" 2>&1 || { echo "$name failed:"; tail -3 "$out.log"; return 1; }
  t1=$(date +%s.%N)
  printf '| %s | %s | t_c/%s | %s | %.0f |\n' "$name" "$f" "$div" "$settle" "$(echo "$t1 - $t0" | bc -l)"
}

echo "| run | f_o [1/s] | time step | settle fraction | wall [s] |"
echo "|---|---|---|---|---|"
for v in $variants; do
  case $v in
    ref) run_variant ref 0.01 50 1e-4 ;;
    replica) run_variant replica 0.01 50 1e-4 "$(( $(param dem seed) + 1 ))" ;;
    replica2) run_variant replica2 0.01 50 1e-4 "$(( $(param dem seed) + 3 ))" ;;
    f02) run_variant f02 0.02 50 1e-4 "$(( $(param dem seed) + 2 ))" ;;
    f04) run_variant f04 0.04 50 1e-4 "$(( $(param dem seed) + 2 ))" ;;
    dt25) run_variant dt25 0.01 25 1e-4 ;;
    f04_dt25) run_variant f04_dt25 0.04 25 1e-4 ;;
    all) run_variant all 0.04 25 1e-3 ;;
    tc50:* | tc25:*) run_variant "${v%%:*}_s${v#*:}" 0.01 "${v:2:2}" 1e-4 "${v#*:}" ;;
    *) echo "unknown variant $v" >&2; exit 2 ;;
  esac
done
echo
# Realizations of both time steps (tc50:N, tc25:N): the t_c/25 runs pooled against the t_c/50 ones.
tc50=() tc25=()
for d in "$work"/tc50_s*/; do [ -f "$d/fields.h5" ] && tc50+=("${d%/}"); done
for d in "$work"/tc25_s*/; do [ -f "$d/fields.h5" ] && tc25+=("${d%/}"); done
if [ ! -f "$work/ref/fields.h5" ]; then
  if [ ${#tc50[@]} -ge 3 ] && [ ${#tc25[@]} -ge 2 ]; then
    rest=$(IFS=,; echo "${tc50[*]:2}")
    /usr/bin/python3 "$here/bench/shortcut_compare.py" "${tc50[0]}" "${tc50[1]}" "${tc25[@]}" \
      "--realizations=$rest" --pooled
  else
    echo "no reference run (ref) and fewer than 3 tc50 / 2 tc25 realizations in $work: nothing to compare" >&2
  fi
  exit 0
fi
fast=()
for v in $variants; do case $v in ref | replica | replica2 | *:*) ;; *) fast+=("$work/$v") ;; esac; done
realizations=()
[ -f "$work/replica2/fields.h5" ] && realizations+=("--realizations=$work/replica2")
/usr/bin/python3 "$here/bench/shortcut_compare.py" "$work/ref" "$work/replica" "${fast[@]}" "${realizations[@]}"
