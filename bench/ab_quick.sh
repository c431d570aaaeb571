#!/usr/bin/env bash
# A/B timing of two shearband binaries on split_bottom_quick: 0.2 s of shear resumed
# from the DEM bench's settled checkpoint (run bench/run_dem_bench.sh once first),
# the two binaries alternated ROUNDS times, with the per-thread breakdown of
# dem_summary.json. On a shared, noisy machine only pairs run side by side compare.
#
#   bash bench/ab_quick.sh OLD_BINARY NEW_BINARY [ROUNDS=4] [THREADS=2] [BALANCE=adaptive]
set -u
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/.." && pwd)"
old=$1 new=$2 rounds=${3:-4} th=${4:-2} bal=${5:-adaptive}
src="$root/build/bench/quick_settled"
[ -f "$src/checkpoint.h5" ] || { echo "no $src/checkpoint.h5: run bench/run_dem_bench.sh first"; exit 2; }
for r in $(seq "$rounds"); do
  for b in old new; do
    bin=${!b}
    d="${TMPDIR:-/tmp}/ab_quick_$b"; rm -rf "$d"; cp -r "$src" "$d"
    "$bin" dem "$root/inputs/split_bottom_quick.prm" -o "$d" --resume --threads "$th" --set "dem/end time=0.25" --set "averaging/enabled=false" \
      --set "dem/snapshot interval=0" --set "dem/load balance=$bal" --quiet > "$d.log" 2>&1 ||
      { echo "ab_quick: the $b binary failed: $(tail -1 "$d.log")"; exit 1; }
    python3 - "$d/dem_summary.json" "$b" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
g = lambda k: " / ".join("%.3f" % v for v in s.get(k + "_seconds_per_thread", [float("nan")]))
print("%s wall %.3f list %.3f pair %s integrate %s wait %s remote %s shares %s" % (
    sys.argv[2], s["wall_seconds_this_run"], s["list_build_seconds"], g("pair_force"), g("integrate"),
    g("wait"), g("remote"), s["work_shares"]))
PY
  done
done
