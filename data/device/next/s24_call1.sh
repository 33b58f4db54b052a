#!/usr/bin/env bash
# Session 24, first call: 1. the whole parity test (covers ca7fa89's ChangedCopy simplifications and d1c80a9's
# finite_on_threads, neither run on a GPU yet); 2. the gmg profile (V-cycle) with the backend now set to cuda
# (tests/gpu/profile_gmg.sh; session 23's two runs profiled the CPU backend).
#   timeout 420 bash data/device/next/s24_call1.sh
set -uo pipefail
R=${OUT:-$PWD/device-out}; mkdir -p "$R"
export PERITHERM_DATA_DIR=$PWD/data
nvidia-smi --query-gpu=name,driver_version,clocks.max.sm --format=csv > "$R/gpu.txt" 2>&1
PARITY_ALL=1 PARITY_TIMEOUT=${PARITY_TIMEOUT:-130} timeout $(( ${PARITY_TIMEOUT:-130} + 10 )) bash data/device/next/s10_parity.sh
OUT=$R CYCLE=1 NCU_TIMEOUT=${NCU_TIMEOUT:-190} NSYS_TIMEOUT=${NSYS_TIMEOUT:-60} bash tests/gpu/profile_gmg.sh
tail -5 "$R/gmg_ncu.log"; wc -l "$R/gmg_ncu.csv"; tail -40 "$R/gmg_nsys.txt" | cut -c1-200
