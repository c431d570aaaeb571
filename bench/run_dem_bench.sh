#!/usr/bin/env bash
# DEM speed benchmark: shearband against LAMMPS (Debian `lammps`, binary lmp) on
# the same settled packing, parameters, time step and skin, in one run, as a ratio
# (the machines are shared and noisy: only ratios measured together mean much).
#
#   bash bench/run_dem_bench.sh [build-dir]      # default build/
#
# 1. LAMMPS settles ../shared/bench/lammps/in.settle once (cached in
#    BUILD/bench/lammps/settled.dump) and times in.bench: 10,000 steps.
# 2. shearband runs inputs/box.prm from that dump for the same 10,000 steps at
#    1 and 2 threads.
# 3. shearband runs inputs/split_bottom_quick.prm: settle + 0.05 s once, then
#    0.3 s of shear resumed from that checkpoint at 1 and 2 threads (2 threads with
#    dem/load balance = fixed and = adaptive).
# 4. Two independent 1-thread runs at once (box, and quick scene): what the two cores give together
#    (on the project machine they share memory bandwidth; this bounds the speed-up). The
#    quick scene's pair is pinned to CPU 0 and CPU 1 (taskset) and each rate is printed:
#    a 2-thread run with a fixed split of the rows goes at the slower core's pace, so
#    twice the slower rate bounds its speed-up.
# 5. bench/run_poly_bench.sh: the dense polydisperse packing against LAMMPS.
# The runs go in REPEAT rounds (default 5): LAMMPS, then shearband's 1-thread and
# 2-thread runs of a scene one after the other. Every rate is the best of its REPEAT
# runs (a slow run only says that something else ran); each ratio is given of the
# bests and, per round, as the median and range of the REPEAT rounds' ratios: the
# host's load changes within minutes (a run's rate by up to 40 %), and only runs
# made seconds apart compare reliably. Prints a table of particle-steps
# per second and the ratios.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/.." && pwd)"
build="$(cd "${1:-$root/build}" && pwd)"
bin="$build/shearband"
lammps_inputs="$root/../shared/bench/lammps"
work="$build/bench"
mkdir -p "$work/lammps"
[ -x "$bin" ] || { echo "no $bin: build first (bash scripts/build.sh)"; exit 2; }
command -v lmp >/dev/null || { echo "lmp not found: apt-get install lammps (scripts/install-deps.sh)"; exit 2; }
repeat="${REPEAT:-5}"
source "$here/rates.sh"

cd "$work/lammps"
cp "$lammps_inputs"/in.settle "$lammps_inputs"/in.bench .
if [ ! -f settled.dump ] || [ ! -f settled.restart ]; then
  echo "LAMMPS: settling the packing (20,000 steps) ..."
  lmp -in in.settle -log settle.log >/dev/null
fi
lmp_run() {
  lmp -in in.bench -log bench.log >/dev/null
  lmp_rate_of bench.log
}


box_rate() {  # threads [load balance]
  "$bin" dem "$root/inputs/box.prm" -o "$work/box_t$1" --threads "$1" --set "dem/load balance=${2:-fixed}" \
    --set "particles/initial file=$work/lammps/settled.dump" --set "dem/end time=0.1" > "$work/box_t$1.log" 2>&1
  rate_of "$work/box_t$1.log"
}
# Rounds of LAMMPS, 1 thread, 2 threads fixed, 2 threads adaptive, one after the
# other: each round's ratios compare runs made within seconds of each other.
lmp_all=(); box1_all=(); box2_all=(); box2a_all=()
for k in $(seq "$repeat"); do
  lmp_all+=("$(lmp_run)"); box1_all+=("$(box_rate 1)"); box2_all+=("$(box_rate 2)"); box2a_all+=("$(box_rate 2 adaptive)")
done
lmp_atoms=$(awk '/^Loop time of/ {print $12}' "$work/lammps/bench.log")
lmp_steps=$(awk '/^Loop time of/ {print $9}' "$work/lammps/bench.log")
lmp_rate=$(best_of "${lmp_all[@]}"); box1=$(best_of "${box1_all[@]}")
box2=$(best_of "${box2_all[@]}"); box2a=$(best_of "${box2a_all[@]}")
# The machine's own ceiling for two threads: two independent 1-thread runs at once.
"$bin" dem "$root/inputs/box.prm" -o "$work/box_pa" --threads 1 --set "particles/initial file=$work/lammps/settled.dump" \
  --set "dem/end time=0.1" > "$work/box_pa.log" 2>&1 &
"$bin" dem "$root/inputs/box.prm" -o "$work/box_pb" --threads 1 --set "particles/initial file=$work/lammps/settled.dump" \
  --set "dem/end time=0.1" > "$work/box_pb.log" 2>&1
wait
pair=$(awk -v a="$(rate_of "$work/box_pa.log")" -v b="$(rate_of "$work/box_pb.log")" 'BEGIN {printf "%.3g", a + b}')

if [ ! -f "$work/quick_settled/checkpoint.h5" ] || [ "$bin" -nt "$work/quick_settled/checkpoint.h5" ]; then
  "$bin" dem "$root/inputs/split_bottom_quick.prm" -o "$work/quick_settled" --set "dem/end time=0.05" --set "averaging/enabled=false" \
    --set "dem/snapshot interval=0" > "$work/quick_settle.log" 2>&1
fi
quick_rate() {  # threads [load balance]
  rm -rf "$work/quick_t$1"; cp -r "$work/quick_settled" "$work/quick_t$1"
  "$bin" dem "$root/inputs/split_bottom_quick.prm" -o "$work/quick_t$1" --resume --threads "$1" \
    --set "dem/load balance=${2:-fixed}" --set "dem/end time=0.35" --set "dem/snapshot interval=0" --set "averaging/enabled=false" \
    > "$work/quick_t$1.log" 2>&1
  rate_of "$work/quick_t$1.log"
}
quick1_all=(); quick2_all=(); quick2a_all=()
for k in $(seq "$repeat"); do
  quick1_all+=("$(quick_rate 1)"); quick2_all+=("$(quick_rate 2)"); quick2a_all+=("$(quick_rate 2 adaptive)")
done
quick1=$(best_of "${quick1_all[@]}"); quick2=$(best_of "${quick2_all[@]}"); quick2a=$(best_of "${quick2a_all[@]}")
# The quick scene's own ceiling: two independent 1-thread runs at once.
rm -rf "$work/quick_pa" "$work/quick_pb"
cp -r "$work/quick_settled" "$work/quick_pa"; cp -r "$work/quick_settled" "$work/quick_pb"
pin() { if command -v taskset >/dev/null && [ "$(nproc)" -ge 2 ]; then taskset -c "$1" "${@:2}"; else "${@:2}"; fi; }
cpu=0
for side in a b; do
  pin "$cpu" "$bin" dem "$root/inputs/split_bottom_quick.prm" -o "$work/quick_p$side" --resume --threads 1 \
    --set "dem/end time=0.35" --set "dem/snapshot interval=0" --set "averaging/enabled=false" > "$work/quick_p$side.log" 2>&1 &
  cpu=$((cpu + 1))
done
wait
quick_a=$(rate_of "$work/quick_pa.log"); quick_b=$(rate_of "$work/quick_pb.log")
quick_pair=$(awk -v a="$quick_a" -v b="$quick_b" 'BEGIN {printf "%.3g", a + b}')
quick_slow=$(awk -v a="$quick_a" -v b="$quick_b" 'BEGIN {printf "%.3g", 2 * (a < b ? a : b)}')
quick_n=$(sed -n 's/.* \([0-9]*\) mobile.*/\1/p' "$work/quick_t1.log" | head -1)

ratio() { awk -v a="$1" -v b="$2" 'BEGIN {printf "%.2f", a / b}'; }
echo
echo "Rates: the best of $repeat runs. Ratios: of the bests, and per round (the runs of one round"
echo "follow each other within seconds): median (lowest-highest) of the $repeat rounds."
echo
echo "| system | code | threads | particle-steps/s | ratio of the bests | ratio per round |"
echo "|---|---|---|---|---|---|"
echo "| box, ${lmp_atoms} spheres, ${lmp_steps} steps | LAMMPS gran/hooke | 1 | $lmp_rate | 1.00 | |"
echo "| box | shearband | 1 | $box1 | $(ratio "$box1" "$lmp_rate") x LAMMPS | $(per_round "${box1_all[*]}" "${lmp_all[*]}") x LAMMPS |"
echo "| box | shearband, fixed balance | 2 | $box2 | $(ratio "$box2" "$box1") x 1 thread | $(per_round "${box2_all[*]}" "${box1_all[*]}") |"
echo "| box | shearband, adaptive balance | 2 | $box2a | $(ratio "$box2a" "$box1") x 1 thread | $(per_round "${box2a_all[*]}" "${box1_all[*]}") |"
echo "| box | 2 independent 1-thread shearband runs at once (the machine's ceiling) | 1+1 | $pair | $(ratio "$pair" "$box1") x 1 thread | |"
echo "| split_bottom_quick, ${quick_n} mobile, 0.3 s shear | shearband | 1 | $quick1 | $(ratio "$quick1" "$lmp_rate") x LAMMPS box | |"
echo "| split_bottom_quick | shearband, fixed balance | 2 | $quick2 | $(ratio "$quick2" "$quick1") x 1 thread | $(per_round "${quick2_all[*]}" "${quick1_all[*]}") |"
echo "| split_bottom_quick | shearband, adaptive balance | 2 | $quick2a | $(ratio "$quick2a" "$quick1") x 1 thread | $(per_round "${quick2a_all[*]}" "${quick1_all[*]}") |"
echo "| split_bottom_quick | 2 independent 1-thread runs at once (the machine's ceiling) | 1+1 | $quick_pair | $(ratio "$quick_pair" "$quick1") x 1 thread | |"
echo "| split_bottom_quick | the same two runs: CPU 0 / CPU 1 | 1, 1 | $quick_a / $quick_b | $(ratio "$quick_b" "$quick_a") | |"
echo "| split_bottom_quick | twice the slower of the two (bound for a fixed row split) | 1+1 | $quick_slow | $(ratio "$quick_slow" "$quick1") x 1 thread | |"
# Where the quick scene's time went (the last 1-thread run and the last 2-thread,
# adaptive run; dem_summary.json): per thread, seconds of integration, pair forces,
# waits at the step's barriers and remote adds, and the list rebuilds.
echo
echo "| split_bottom_quick run | wall [s] | list rebuilds [s] | integrate [s] | pair [s] | wait [s] | remote [s] |"
echo "|---|---|---|---|---|---|---|"
for run in quick_t1 quick_t2; do
  python3 - "$work/$run/dem_summary.json" "$run" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
col = lambda k: " / ".join("%.3f" % v for v in s[k + "_seconds_per_thread"])
print("| %s (%d thread(s), %s) | %.3f | %.3f | %s | %s | %s | %s |" % (
    sys.argv[2], s["threads"], s["load_balance"], s["wall_seconds_this_run"], s["list_build_seconds"],
    col("integrate"), col("pair_force"), col("wait"), col("remote")))
PY
done

# The dense, still-compacting polydisperse packing against LAMMPS (bench/run_poly_bench.sh).
echo
bash "$here/run_poly_bench.sh" "$build"
