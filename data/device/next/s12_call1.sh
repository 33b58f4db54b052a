#!/usr/bin/env bash
# Session 12, call 1 (GPU machine, carry build-cuda-carry): the parity cases of
# data/device/next/s10_parity.sh ([verlet], [gmg], weak_nodes on the device), then
# data/device/next/s12_batch.txt with what is left of CALL_BUDGET seconds.
#   PARITY_TIMEOUT=90 CALL_BUDGET=560 bash data/device/next/s12_call1.sh
set -uo pipefail
R=${OUT:-$PWD/device-out}; mkdir -p "$R"
T0=$SECONDS
bash data/device/next/s10_parity.sh
left=$(( ${CALL_BUDGET:-560} - (SECONDS - T0) ))
echo "parity took $((SECONDS - T0)) s; batch budget ${left} s" | tee -a "$R/device.txt"
if [ "$left" -gt 60 ]; then
  JOBS=${JOBS:-1} BATCH_BUDGET=$left JOB_TIMEOUT=${JOB_TIMEOUT:-300} \
    bash tests/gpu/device_batch.sh ${BATCH_FILE:-data/device/next/s12_batch.txt} 2>&1 | tail -25
fi
ls -la "$R"
