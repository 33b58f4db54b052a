#!/usr/bin/env bash
# Branch gpu-staging, or main with data/device/next/gpu_staging.patch applied (written in session 22, not yet
# run on a GPU): the whole parity test with this branch's
# binary (the pinned staging of the host <-> device copies), then two rows with it
# (data/device/next/s22_staging_ab.txt) and the same two with main's HEAD (s22_staging_ab_base.txt), each
# on what is left of the call. Carry, from a checkout of this branch: tests/gpu/prepare_device_build.sh, then
# tests/gpu/prepare_baseline.sh HEAD (move build-cuda-carry/bin/bench_cuda out: tests/gpu/travel_size.sh; the tree and the carry
# must stay under 64 MiB in disk blocks). Merge into main only when the parity test passes:
#   CALL_BUDGET=175 timeout 185 bash data/device/next/s22_staging_ab.sh
set -uo pipefail
T0=$SECONDS
left() { echo $(( ${CALL_BUDGET:-330} - (SECONDS - T0) - 5 )); }
PARITY_ALL=1 PARITY_TIMEOUT=${PARITY_TIMEOUT:-100} timeout $(( ${PARITY_TIMEOUT:-100} + 10 )) bash data/device/next/s10_parity.sh
l=$(left); [ "$l" -ge 40 ] || { echo "s22_staging_ab: ${l} s left after the parity test: no batch"; exit 0; }
echo "s22_staging_ab: HEAD batch with ${l} s"
FRESH=1 JOBS=1 BATCH_BUDGET=$l JOB_TIMEOUT=90 timeout $(( l + 5 )) bash tests/gpu/device_batch.sh data/device/next/s22_staging_ab.txt
l=$(left); [ "$l" -ge 30 ] || { echo "s22_staging_ab: ${l} s left: no baseline batch"; exit 0; }
echo "s22_staging_ab: baseline batch with ${l} s"
FRESH=1 BASELINE=1 JOBS=1 BATCH_BUDGET=$l JOB_TIMEOUT=90 timeout $(( l + 5 )) bash tests/gpu/device_batch.sh data/device/next/s22_staging_ab_base.txt
