#!/usr/bin/env bash
# Session 13, call 1 (GPU machine, carry build-cuda-carry with baseline/, made by
#   JOBS=2 bash tests/gpu/prepare_device_build.sh && JOBS=2 bash tests/gpu/prepare_baseline.sh ebd5f5f):
# 1. the whole parity test (all 13 cases; [gmg]'s floating plate with session 12's test fix);
# 2. A/B in the same call: s13_ab.txt with the baseline (ebd5f5f) and with this build (about 300 s);
# 3. diagnosis D1 (s13_d1.txt: Eq. A1 in place of the computed profiles, v 0.05, w 10 and 15 mm;
#    docs/validation.md, pre-registered in session 12; about 230 s);
# 4. the Fig. 6 batch s13_batch.txt with what is left of CALL_BUDGET.
# ONLY_BATCH=1 (the next calls): step 4 alone, with the whole CALL_BUDGET.
# Everything is packed into one s13_call.tgz at the end (at most 8 files come back).
#   PARITY_TIMEOUT=120 CALL_BUDGET=560 timeout 590 bash data/device/next/s13_call1.sh
#   ONLY_BATCH=1 CALL_BUDGET=560 timeout 590 bash data/device/next/s13_call1.sh
set -uo pipefail
R=${OUT:-$PWD/device-out}; mkdir -p "$R"
export PERITHERM_DATA_DIR=$PWD/data
T0=$SECONDS
if [ -z "${ONLY_BATCH:-}" ]; then
  # 1. the whole parity test (13 cases, [verlet] and [gmg] with its floating plate among them)
  export LD_LIBRARY_PATH=$PWD/build-cuda-carry/libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}
  nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee "$R/device.txt"
  strings build-cuda-carry/libs/libperitherm.so | grep -m1 -E '^@?[0-9a-f]{12}(-dirty)?$' | tr -d @ | sed 's/^/build commit /' | tee -a "$R/device.txt"
  t=$SECONDS
  timeout -k 5 "${PARITY_TIMEOUT:-120}" build-cuda-carry/tests/test_cuda_parity -d yes > "$R/parity_all.log" 2>&1
  echo "parity (all cases): rc=$? in $((SECONDS - t)) s" | tee -a "$R/device.txt"
  tail -n 4 "$R/parity_all.log" | tee -a "$R/device.txt"
  gzip -9 "$R/parity_all.log"
  if [ -x build-cuda-carry/baseline/peritherm ]; then
    echo "baseline $(cat build-cuda-carry/baseline/COMMIT 2>/dev/null)" | tee -a "$R/device.txt"
    BASELINE=1 BATCH_NAME=s13_ab_base JOBS=1 BATCH_BUDGET=185 JOB_TIMEOUT=170 \
      bash tests/gpu/device_batch.sh data/device/next/s13_ab.txt 2>&1 | tail -6
    BATCH_NAME=s13_ab_new JOBS=1 BATCH_BUDGET=185 JOB_TIMEOUT=170 \
      bash tests/gpu/device_batch.sh data/device/next/s13_ab.txt 2>&1 | tail -6
  else
    echo "no build-cuda-carry/baseline: A/B left out" | tee -a "$R/device.txt"
  fi
  left=$(( ${CALL_BUDGET:-560} - (SECONDS - T0) ))
  BATCH_NAME=s13_d1 JOBS=1 BATCH_BUDGET=$(( left < 260 ? left : 260 )) JOB_TIMEOUT=200 \
    bash tests/gpu/device_batch.sh data/device/next/s13_d1.txt 2>&1 | tail -5
fi
left=$(( ${CALL_BUDGET:-560} - (SECONDS - T0) ))
echo "steps 1-3 took $((SECONDS - T0)) s; batch budget ${left} s" | tee -a "$R/device.txt"
if [ "$left" -gt 60 ]; then
  BATCH_NAME=s13_batch_$(date +%H%M) JOBS=${JOBS:-1} BATCH_BUDGET=$left JOB_TIMEOUT=${JOB_TIMEOUT:-300} \
    bash tests/gpu/device_batch.sh data/device/next/s13_batch.txt 2>&1 | tail -16
fi
( cd "$R" && tar czf /tmp/s13_call.tgz . && rm -f ./* && mv /tmp/s13_call.tgz . )
ls -la "$R"
