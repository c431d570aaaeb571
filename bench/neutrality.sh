#!/usr/bin/env bash
# Is a refactor neutral? The outputs of the binary before and after, bit for bit:
#  - the DEM: split_bottom_quick settled and sheared for 0.2 s, at 1 and at 2 threads with
#    dem/load balance = fixed: every dataset of checkpoint.h5 and fields.h5;
#  - the pipeline: shearband run on the CI scene: fields.h5, law.json, laws/, and every
#    prediction.h5 (datasets and numeric attributes; JSON without code, dates and times).
# Record on the commit before the change, check on the commit after (about 3 minutes each):
#
#   bash bench/neutrality.sh record /tmp/before.json
#   bash bench/neutrality.sh check /tmp/before.json      # exit 1 and the differing outputs
#
# SHEARBAND (default build/shearband) chooses the binary; WORK the scratch directory.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/.." && pwd)"
mode=${1:-} file=${2:-}
[ "$mode" = record ] || [ "$mode" = check ] || { echo "usage: bash bench/neutrality.sh record|check FILE.json"; exit 2; }
[ -n "$file" ] || { echo "usage: bash bench/neutrality.sh record|check FILE.json"; exit 2; }
bin=${SHEARBAND:-$root/build/shearband}
work=${WORK:-${TMPDIR:-/tmp}/shearband_neutrality}
rm -rf "$work"; mkdir -p "$work"
for t in 1 2; do
  echo "neutrality: DEM split_bottom_quick, 0.2 s of shear, $t thread(s)"
  "$bin" dem "$root/inputs/split_bottom_quick.prm" -o "$work/quick_t$t" -q --threads "$t" \
    --set "dem/end time=0.2" --set "averaging/start time=0.1" --set "dem/load balance=fixed" \
    --set "dem/snapshot interval=0" --set "dem/vtu interval=0" > "$work/quick_t$t.log" 2>&1 ||
    { echo "neutrality: the DEM run failed: $(tail -1 "$work/quick_t$t.log")"; exit 2; }
done
echo "neutrality: shearband run on the CI scene"
"$bin" run "$root/inputs/split_bottom_ci.prm" -o "$work/ci" --threads 1 > "$work/ci.log" 2>&1 ||
  { echo "neutrality: the pipeline failed: $(tail -1 "$work/ci.log")"; exit 2; }
rm -rf "$work/quick_t1/vtu" "$work/quick_t2/vtu"
/usr/bin/python3 "$here/neutrality_digest.py" "quick_t1=$work/quick_t1" "quick_t2=$work/quick_t2" "ci=$work/ci" \
  > "$work/digests.json"
if [ "$mode" = record ]; then
  cp "$work/digests.json" "$file"
  echo "neutrality: $(grep -c '"' "$file") digests recorded in $file"
  exit 0
fi
/usr/bin/python3 - "$file" "$work/digests.json" <<'PY'
import json, sys
before, after = (json.load(open(p)) for p in sys.argv[1:3])
diff = []
for name in sorted(set(before) | set(after)):
    a, b = before.get(name), after.get(name)
    if a == b:
        continue
    if isinstance(a, dict) and isinstance(b, dict):
        keys = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
        diff.append(f"{name}: {', '.join(keys[:8])}{' ...' if len(keys) > 8 else ''}")
    else:
        diff.append(f"{name}: {'missing before' if a is None else 'missing after' if b is None else 'differs'}")
print(f"neutrality: {len(before)} files before, {len(after)} after; {len(diff)} differ")
for line in diff:
    print("  " + line)
sys.exit(1 if diff else 0)
PY
