#!/usr/bin/env bash
# Session 8, call 2 (on the GPU machine, carry build-cuda-carry built in /work/main):
# the new parity cases ([gmg]: the GPU rigid-mode projection on a floating plate;
# [verlet]: the device time loop), then data/device/next/s8_call2.txt (gmg against
# block-Jacobi on 200 steps of fig13_delta0.2, three Fig. 6 cases).
#   PARITY_TIMEOUT=130 BATCH_BUDGET=300 bash data/device/next/s8_call2.sh
set -uo pipefail
export PERITHERM_DATA_DIR=$PWD/data
export LD_LIBRARY_PATH=$PWD/build-cuda-carry/libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}
R=${OUT:-$PWD/device-out}; mkdir -p "$R"
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee "$R/device.txt"
t=$SECONDS
timeout -k 5 "${PARITY_TIMEOUT:-130}" build-cuda-carry/tests/test_cuda_parity "[gmg],[verlet]" > "$R/parity.log" 2>&1
echo "parity [gmg],[verlet]: rc=$? in $((SECONDS - t)) s" | tee -a "$R/device.txt"
tail -4 "$R/parity.log"
JOBS=1 BATCH_BUDGET=${BATCH_BUDGET:-300} JOB_TIMEOUT=${JOB_TIMEOUT:-110} bash tests/gpu/device_batch.sh data/device/next/s8_call2.txt 2>&1 | tail -25
gzip -9 "$R/parity.log"
ls -la "$R"
