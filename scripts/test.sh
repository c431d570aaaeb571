#!/usr/bin/env bash
# The test command: builds (if needed) and runs the whole suite with CTest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
ctest --test-dir build --output-on-failure -j 2 "$@"
