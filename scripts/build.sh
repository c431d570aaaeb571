#!/usr/bin/env bash
# Configures and builds shearband in build/ (Release, -j2: one deal.II translation
# unit needs up to 1.8 GB and 45 s; the project machine has 2 cores).
set -euo pipefail
cd "$(dirname "$0")/.."
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j "${SHEARBAND_JOBS:-2}"
