#!/usr/bin/env bash
# Installs Peritherm's Debian packages (bookworm) and builds it into ./build.
#   ./setup.sh            install packages (if missing) and build
#   SKIP_APT=1 ./setup.sh build only
#   BUILD_DIR=dir CUDA=ON ./setup.sh   another build folder / the CUDA backend
set -euo pipefail
cd "$(dirname "$0")"
BUILD_DIR=${BUILD_DIR:-build}
CUDA=${CUDA:-OFF}
PKGS="build-essential cmake pkg-config libeigen3-dev libsundials-dev libyaml-cpp-dev libhdf5-dev catch2 libpng-dev libopenmpi-dev openmpi-bin"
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
