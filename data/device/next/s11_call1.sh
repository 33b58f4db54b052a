#!/usr/bin/env bash
# Session 11, call 1 (GPU machine, carry build-cuda-carry at ac392e2): the parity cases of
# data/device/next/s10_parity.sh ([verlet], [gmg], weak_nodes on the device), then the
# batch of data/device/next/s8_call2.txt with what is left of the call.
#   PARITY_TIMEOUT=90 BATCH_BUDGET=280 bash data/device/next/s11_call1.sh
set -uo pipefail
R=${OUT:-$PWD/device-out}; mkdir -p "$R"
bash data/device/next/s10_parity.sh
JOBS=1 BATCH_BUDGET=${BATCH_BUDGET:-280} JOB_TIMEOUT=${JOB_TIMEOUT:-110} \
  bash tests/gpu/device_batch.sh data/device/next/s8_call2.txt 2>&1 | tail -25
ls -la "$R"
