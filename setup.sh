#!/usr/bin/env bash
# Installs Peritherm's Debian packages (bookworm) and builds it into ./build.
#   ./setup.sh            install packages (if missing) and build
#   SKIP_APT=1 ./setup.sh build only
#   BUILD_DIR=dir CUDA=ON ./setup.sh   another build folder / the CUDA backend
#   XDMF_READER=1 ./setup.sh  also ParaView (pvpython + VTK's XDMF reader, ~1.2 GB) for the XDMF reader tests
set -euo pipefail
cd "$(dirname "$0")"
BUILD_DIR=${BUILD_DIR:-build}
CUDA=${CUDA:-OFF}
PKGS="build-essential cmake pkg-config libeigen3-dev libsundials-dev libyaml-cpp-dev libhdf5-dev catch2 libopenmpi-dev openmpi-bin"
# peritherm plot (framework/app/peritherm_plot.py) draws with matplotlib from the HDF5 file
PKGS="$PKGS python3 python3-numpy python3-h5py python3-matplotlib"
# Debian's python3-vtk9 has no XDMF module; python3-paraview brings vtkmodules.vtkIOXdmf2
if [ -n "${XDMF_READER:-}" ]; then PKGS="$PKGS paraview python3-paraview"; fi
if [ -z "${SKIP_APT:-}" ]; then
  missing=""
  for p in $PKGS; do dpkg -s "$p" >/dev/null 2>&1 || missing="$missing $p"; done
  if [ -n "$missing" ]; then
    SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    echo "[setup] installing:$missing"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends $missing
  fi
fi
cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=Release -DPERITHERM_ENABLE_CUDA="$CUDA" >/dev/null
cmake --build "$BUILD_DIR" -j"$(nproc)"
echo "[setup] built: $BUILD_DIR/bin/peritherm"
