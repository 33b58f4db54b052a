#!/usr/bin/env bash
# Session 23, first call (any card): main + data/device/next/gpu_staging.patch (the pinned staging of the
# host <-> device copies) in build-cuda-carry, main's HEAD (099728a) as build-cuda-carry/baseline.
# 1. the whole parity test with the staging binary; 2. the A/B of s22_staging_ab (f13 and f5c, gmg V + lag 10,
# extrapolated) with both binaries; 3. on what is left, the rows of s22_h100.txt (ncg extrapolated at 67.5k
# and 405k, the f13 previous-guess baseline) with the staging binary if its parity test passed, else HEAD's.
#   CALL_BUDGET=570 timeout 580 bash data/device/next/s23_call1.sh
set -uo pipefail
T0=$SECONDS
R=${OUT:-$PWD/device-out}; mkdir -p "$R"
left() { echo $(( ${CALL_BUDGET:-570} - (SECONDS - T0) - 5 )); }
PARITY_ALL=1 PARITY_TIMEOUT=${PARITY_TIMEOUT:-110} timeout $(( ${PARITY_TIMEOUT:-110} + 10 )) bash data/device/next/s10_parity.sh
ok=0; grep -q 'parity \[cuda\]: rc=0 ' "$R/device.txt" && ok=1
echo "s23_call1: staging parity passed=$ok"
l=$(left); [ "$l" -ge 40 ] || { echo "s23_call1: ${l} s left after the parity test: no batch"; exit 0; }
FRESH=1 JOBS=1 BATCH_BUDGET=$(( l < 100 ? l : 100 )) JOB_TIMEOUT=60 timeout 110 bash tests/gpu/device_batch.sh data/device/next/s22_staging_ab.txt
l=$(left); [ "$l" -ge 30 ] || { echo "s23_call1: ${l} s left: no baseline batch"; exit 0; }
FRESH=1 BASELINE=1 JOBS=1 BATCH_BUDGET=$(( l < 100 ? l : 100 )) JOB_TIMEOUT=60 timeout 110 bash tests/gpu/device_batch.sh data/device/next/s22_staging_ab_base.txt
l=$(left)
if [ "$l" -ge 60 ]; then
  B=; [ "$ok" = 1 ] || B=1
  echo "s23_call1: rows with at most 220 s of $(( l - 20 )) (BASELINE=${B:-none})"
  BASELINE=$B FRESH=1 JOBS=1 BATCH_BUDGET=$(( l - 20 < 220 ? l - 20 : 220 )) JOB_TIMEOUT=120 timeout $(( l - 20 < 220 ? l - 15 : 225 )) \
    bash tests/gpu/device_batch.sh data/device/next/s23_rows.txt
fi
# 4. with what is left (>= 100 s): the gmg profile (V-cycle; ncu per kernel inside the PCG's graphs)
l=$(( $(left) - 20 ))
if [ "$l" -ge 100 ]; then
  echo "s23_call1: gmg profile with ${l} s"
  OUT=$R CYCLE=1 NCU_TIMEOUT=$(( l * 6 / 10 )) NSYS_TIMEOUT=$(( l * 3 / 10 )) bash tests/gpu/profile_gmg.sh 2>&1 | tail -3
fi
# at most 8 files come back: all but the result files (NAME-h5.tgz) in one
( cd "$R" && find . -maxdepth 1 -type f ! -name '*-h5.tgz' -printf '%P\n' > /tmp/s23_pack.txt &&
  tar czf /tmp/s23_c1.tgz -T /tmp/s23_pack.txt && xargs rm -f < /tmp/s23_pack.txt && mv /tmp/s23_c1.tgz . )
