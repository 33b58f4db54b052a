#!/usr/bin/env bash
# Session 22 on an H100 (kind nvidia-h100-x1): the whole parity test, then the extrapolated warm start's rows
# and one baseline (data/device/next/s22_h100.txt) on what is left of the call:
#   CALL_BUDGET=420 timeout 430 bash data/device/next/s22_h100.sh
set -uo pipefail
T0=$SECONDS
PARITY_ALL=1 PARITY_TIMEOUT=${PARITY_TIMEOUT:-150} timeout $(( ${PARITY_TIMEOUT:-150} + 10 )) bash data/device/next/s10_parity.sh
left=$(( ${CALL_BUDGET:-420} - (SECONDS - T0) - 10 ))
if [ "$left" -lt 60 ]; then echo "s22_h100: ${left} s left after the parity test: no batch"; exit 0; fi
echo "s22_h100: batch with ${left} s"
JOBS=1 BATCH_BUDGET=$left JOB_TIMEOUT=120 timeout $(( left + 10 )) bash tests/gpu/device_batch.sh data/device/next/s22_h100.txt
