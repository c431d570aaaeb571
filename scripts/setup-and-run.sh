#!/usr/bin/env bash
# A fresh machine in one command: install every dependency, build, and run the
# main job on the bundled quick scene (until the later stages exist, the main job
# is the DEM run of inputs/split_bottom_quick.prm; output in runs/split_bottom_quick/).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
./build/shearband dem inputs/split_bottom_quick.prm "$@"
