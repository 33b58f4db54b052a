#!/usr/bin/env bash
# Session 19, call 1 (one machine start instead of two): the whole parity test at the head first
# (the GPU code of session 18 has never run: backtracking, the rigid-mode projection for
# block_jacobi, node_thermal on the device), then with what is left the Fig. 6 list
# data/device/next/s19_call1.txt (v 0.2 w 18 gmg, v 0.2 w 17 block-Jacobi neighbour check).
#   CALL_BUDGET=570 timeout 590 bash data/device/next/s19_call1.sh
set -uo pipefail
R=${OUT:-$PWD/device-out}; mkdir -p "$R"
T0=$SECONDS
B=${CALL_BUDGET:-570}
PARITY_ALL=1 PARITY_TIMEOUT=${PARITY_TIMEOUT:-240} bash data/device/next/s10_parity.sh
left=$(( B - (SECONDS - T0) - 15 ))
echo "parity took $((SECONDS - T0)) s; batch budget ${left} s" | tee -a "$R/device.txt"
if [ "$left" -ge 90 ]; then
  BATCH_NAME=s19_c1 JOBS=1 EST_MARGIN=0.5 BATCH_BUDGET=$left JOB_TIMEOUT=450 \
    bash tests/gpu/device_batch.sh data/device/next/s19_call1.txt 2>&1 | tail -12
fi
ls -la "$R"
