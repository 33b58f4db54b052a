#!/usr/bin/env bash
# Session 15, call 2 (call 1 was taken back by the pool before it finished, nothing returned):
# 1. s15_call2.txt: the gmg control pair at delta 0.2 mm (block-Jacobi, gmg V + lag 10) and Fig. 13 at
#    delta 0.15 mm with gmg (the rules in docs/validation.md, "Pre-registered");
# 2. the whole parity test (at most 130 s);
# 3. with what is left (>= 80 s): tests/gpu/profile_gmg.sh with the V-cycle (ncu per kernel inside
#    the PCG's graphs; nsys where installed).
#   CALL_BUDGET=540 timeout 590 bash data/device/next/s15_call2.sh
set -uo pipefail
R=${OUT:-$PWD/device-out}; mkdir -p "$R"
export PERITHERM_DATA_DIR=$PWD/data
T0=$SECONDS
B=${CALL_BUDGET:-540}
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee "$R/device.txt"
KEEP_CHECKPOINTS=${KEEP_CHECKPOINTS:-0} BATCH_NAME=s15_c2_$(date +%H%M) JOBS=1 BATCH_BUDGET=${BATCH_BUDGET:-$((B - 175))} \
  JOB_TIMEOUT=${BATCH_BUDGET:-$((B - 175))} bash tests/gpu/device_batch.sh "${JOBFILE:-data/device/next/s15_call2.txt}" 2>&1 | tail -8
# the whole parity test (session 13: 100 s on an H200), with session 14's resume-counter check
export LD_LIBRARY_PATH="$PWD/build-cuda-carry/libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
pt=$(( B - (SECONDS - T0) - 20 )); [ "$pt" -gt 130 ] && pt=130
if [ -z "${NO_PARITY:-}" ] && [ "$pt" -ge 60 ]; then
  timeout -k 5 "$pt" build-cuda-carry/tests/test_cuda_parity > "$R/parity.log" 2>&1
  echo "parity rc=$? (limit $pt s)" | tee -a "$R/device.txt"; tail -3 "$R/parity.log"
fi
left=$(( B - (SECONDS - T0) - 20 ))
echo "batch took $((SECONDS - T0)) s; profile budget ${left} s" | tee -a "$R/device.txt"
if [ -z "${NO_PROFILE:-}" ] && [ "$left" -ge 80 ]; then
  OUT=$R CYCLE=1 NCU_TIMEOUT=$(( left * 6 / 10 )) NSYS_TIMEOUT=$(( left * 3 / 10 )) bash tests/gpu/profile_gmg.sh 2>&1 | tail -3
fi
( cd "$R" && find . -maxdepth 1 -type f ! -name '*-ckpt.tgz.part-*' -printf '%P\n' > /tmp/s15_pack.txt &&
  tar czf /tmp/s15_call.tgz -T /tmp/s15_pack.txt && xargs rm -f < /tmp/s15_pack.txt && mv /tmp/s15_call.tgz . )
ls -la "$R"
