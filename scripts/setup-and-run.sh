#!/usr/bin/env bash
# A fresh machine in one command: install every dependency, build, and run the
# main job on the bundled quick scene: the whole pipeline (DEM, fields, calibration,
# continuum predictions, comparison, report) in runs/split_bottom_quick/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
./build/shearband run inputs/split_bottom_quick.prm "$@"
