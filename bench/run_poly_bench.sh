#!/usr/bin/env bash
# DEM speed on a polydisperse, still-compacting packing: shearband against LAMMPS
# gran/hooke (frictionless) on the same spheres, as a ratio measured in one run.
#
#   bash bench/run_poly_bench.sh [BUILD_DIR]        # REPEAT=5 rounds by default
#
# LAMMPS pours 10,469 spheres of radii uniform in [0.8, 1.0] mm from a simple cubic
# lattice into the periodic box of ../shared/bench/lammps (bench/lammps/in.settle_poly:
# 0.2 s under gravity, landed and still compacting, Z about 5.8), once, cached in
# BUILD/bench/lammps/settled_poly.dump. Then, in each round, LAMMPS runs 10,000 steps
# from it (bench/lammps/in.bench_poly) and shearband inputs/box.prm from the same dump
# for the same 10,000 steps at 1 thread: the same contact law (k = 120 N/m; LAMMPS'
# damping 2000 1/s times m_eff of a mean pair, 0.0061 kg/s), dt and skin. The overlap
# limit is raised to 30 %: the poured packing still carries its impact overlaps.
# Prints the best rates and the ratio per round (median, lowest-highest).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/.." && pwd)"
build="$(cd "${1:-$root/build}" && pwd)"
bin="$build/shearband"
work="$build/bench"
repeat="${REPEAT:-5}"
source "$here/rates.sh"
[ -x "$bin" ] || { echo "no $bin: build first (bash scripts/build.sh)"; exit 2; }
command -v lmp >/dev/null || { echo "lmp not found: apt-get install lammps (scripts/install-deps.sh)"; exit 2; }
mkdir -p "$work/lammps"
cd "$work/lammps"
cp "$here/lammps/in.settle_poly" "$here/lammps/in.bench_poly" .
if [ ! -f settled_poly.dump ] || [ ! -f settled_poly.restart ]; then
  echo "LAMMPS: pouring the polydisperse packing (20,000 steps) ..."
  lmp -in in.settle_poly -log settle_poly.log >/dev/null
fi
lmp_run() {
  lmp -in in.bench_poly -log bench_poly.log >/dev/null
  lmp_rate_of bench_poly.log
}
ours_run() {
  rm -rf "$work/poly_t1"
  "$bin" dem "$root/inputs/box.prm" -o "$work/poly_t1" --threads 1 --set "particles/initial file=$work/lammps/settled_poly.dump" \
    --set "particles/radius min=0.0008" --set "particles/radius max=0.001" --set "particles/mean radius=0.0009" \
    --set "contact/normal damping=0.0061" --set "dem/overlap limit=0.3" --set "dem/end time=0.1" > "$work/poly_t1.log" 2>&1
  rate_of "$work/poly_t1.log"
}
lmp_all=(); ours_all=()
for k in $(seq "$repeat"); do
  lmp_all+=("$(lmp_run)"); ours_all+=("$(ours_run)")
done
ratios=$(per_round "${ours_all[*]}" "${lmp_all[*]}")
echo
echo "| system | code | threads | particle-steps/s (best of $repeat) | shearband / LAMMPS per round |"
echo "|---|---|---|---|---|"
echo "| polydisperse box, 10,469 spheres, still compacting | LAMMPS gran/hooke | 1 | $(best_of "${lmp_all[@]}") | |"
echo "| polydisperse box | shearband | 1 | $(best_of "${ours_all[@]}") | $ratios |"
