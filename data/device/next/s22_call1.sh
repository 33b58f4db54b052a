#!/usr/bin/env bash
# Session 22, first call (GPU machine, carry build-cuda-carry): the whole parity test, then issue 21's pair
# with the chunked vector sums on what is left of the call, so that one machine start does both (session 21
# lost 764 of its 1,800 s to failed starts before its first call). Ask for kind nvidia-h100-x1 (the parity
# test must pass on an H100); the pair then goes on in later calls on the warm machine:
#   CALL_BUDGET=575 timeout 590 bash data/device/next/s22_call1.sh
#   JOBS=2 BATCH_BUDGET=565 JOB_TIMEOUT=565 timeout 585 bash tests/gpu/device_batch.sh data/device/next/s22_heat.txt
set -uo pipefail
T0=$SECONDS
PARITY_ALL=1 PARITY_TIMEOUT=${PARITY_TIMEOUT:-160} timeout $(( ${PARITY_TIMEOUT:-160} + 10 )) bash data/device/next/s10_parity.sh
left=$(( ${CALL_BUDGET:-575} - (SECONDS - T0) - 10 ))
if [ "$left" -lt 60 ]; then echo "s22_call1: ${left} s left after the parity test: no heat batch"; exit 0; fi
echo "s22_call1: heat pair with ${left} s"
JOBS=2 BATCH_BUDGET=$left JOB_TIMEOUT=$left timeout $(( left + 10 )) bash tests/gpu/device_batch.sh data/device/next/s22_heat.txt
