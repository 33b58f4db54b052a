#!/usr/bin/env bash
# Session 14, call 1 (carry build-cuda-carry from tests/gpu/prepare_device_build.sh, then
#   JOBS=2 bash tests/gpu/prepare_baseline.sh ebd5f5f && JOBS=2 bash tests/gpu/prepare_baseline.sh d6299f3 baseline-d6299f3):
# 0. A/B of Fig. 5c (s14_ab.txt) with d6299f3, ebd5f5f and this build (about 90 s);
# 1. gmg at 67.5k and 405k nodes (s14_gmg.txt; issue 15 item 3: iterations a solve, wall);
# 2. the Fig. 6 batch s14_batch.txt with what is left of CALL_BUDGET (JOBS=1).
# Call 2: four cases at once for the whole call (issue 15 item 8: aggregate throughput against N = 1
#   and 2 of session 12; the estimate rule skips a case when est x JOBS x 1.15 exceeds what is left,
#   so N = 4 needs a whole call): ONLY_BATCH=1 JOBS=4 CALL_BUDGET=560 timeout 590 bash data/device/next/s14_call1.sh
# Later calls: ONLY_BATCH=1 JOBS=1 (or 2) CALL_BUDGET=560 timeout 590 bash data/device/next/s14_call1.sh;
# a case cut in one call goes on in the next (device_batch.sh resumes it on the warm machine).
#   CALL_BUDGET=560 timeout 590 bash data/device/next/s14_call1.sh
# Regenerate the batch after each ingest:
#   /usr/bin/python3 docs/scripts/paper_ensemble.py jobs --figure 6 --budget-seconds 1200 -o data/device/next/s14_batch.txt
set -uo pipefail
R=${OUT:-$PWD/device-out}; mkdir -p "$R"
export PERITHERM_DATA_DIR=$PWD/data
T0=$SECONDS
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee "$R/device.txt"
if [ -z "${ONLY_BATCH:-}" ]; then
  for b in baseline-d6299f3 baseline ""; do
    [ -n "$b" ] && [ ! -x "build-cuda-carry/$b/peritherm" ] && { echo "no build-cuda-carry/$b: left out" | tee -a "$R/device.txt"; continue; }
    FRESH=1 BASELINE=$b BATCH_NAME=s14_ab_${b:-new} JOBS=1 BATCH_BUDGET=45 JOB_TIMEOUT=40 \
      bash tests/gpu/device_batch.sh data/device/next/s14_ab.txt 2>&1 | tail -3
  done
  FRESH=1 BATCH_NAME=s14_gmg JOBS=1 BATCH_BUDGET=${GMG_BUDGET:-230} JOB_TIMEOUT=200 \
    bash tests/gpu/device_batch.sh data/device/next/s14_gmg.txt 2>&1 | tail -5
fi
J=${JOBS:-1}
left=$(( ${CALL_BUDGET:-560} - (SECONDS - T0) ))
echo "step 1 took $((SECONDS - T0)) s; batch budget ${left} s, JOBS=$J" | tee -a "$R/device.txt"
if [ "$left" -gt 60 ]; then
  BATCH_NAME=s14_batch_$(date +%H%M) JOBS=$J BATCH_BUDGET=$left JOB_TIMEOUT=${JOB_TIMEOUT:-$left} \
    bash tests/gpu/device_batch.sh data/device/next/s14_batch.txt 2>&1 | tail -16
fi
# one tarball of everything but the checkpoint parts (KEEP_CHECKPOINTS=1), which stay files of their own
( cd "$R" && find . -maxdepth 1 -type f ! -name '*-ckpt.tgz.part-*' -printf '%P\n' > /tmp/s14_pack.txt &&
  tar czf /tmp/s14_call.tgz -T /tmp/s14_pack.txt && xargs rm -f < /tmp/s14_pack.txt && mv /tmp/s14_call.tgz . )
ls -la "$R"
