#!/usr/bin/env bash
# Installs, with apt-get, every Debian package that shearband's build, tests,
# benchmarks and report need. This is the only set-up step on a fresh machine.
# Idempotent: packages already present are left alone.
set -euo pipefail

packages=(
  # build, and the format check (clang-format, .clang-format)
  build-essential cmake pkg-config clang-format git
  # libraries (deal.II pulls its OpenMPI HDF5, Trilinos, p4est, SUNDIALS)
  libdeal.ii-dev libeigen3-dev libsundials-dev libhdf5-openmpi-dev catch2
  nlohmann-json3-dev
  # JSON scene files (common/parameters.cc: Boost's property tree, header-only)
  libboost-dev
  # gzip-compressed LAMMPS dumps (interop/)
  zlib1g-dev
  openmpi-bin
  # benchmarks: the LAMMPS anchor; the interop round trips (LAMMPS box, LIGGGHTS ring cell)
  lammps liggghts
  # report and h5py checks: Debian's python (/usr/bin/python3), not pyenv's
  python3-numpy python3-h5py python3-matplotlib
  # the ParaView-format tests read the VTU files with VTK's own reader
  python3-vtk9
  # the report's rendering test (headless)
  chromium
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "install-deps: done"
