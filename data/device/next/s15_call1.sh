#!/usr/bin/env bash
# Session 15, call 1 (carry: tests/gpu/prepare_device_build.sh; no baseline binary needed: block-Jacobi of
# the same build is the baseline of the gmg rows):
# 0. s15_gmg.txt: block-Jacobi and gmg V + lag 10 at 67.5k and 405k nodes (about 230 s);
# 0b. with PROFILE=1: tests/gpu/profile_gmg.sh (ncu per kernel and level, nsys if there), summarised here by
#     /usr/bin/python3 docs/scripts/gmg_profile.py gmg_ncu.csv;
# 1. s15_fig13.txt with what is left (cut cases go on in call 2 on the warm machine).
# Call 2: PARITY=1 ONLY_FIG13=1 CALL_BUDGET=560 timeout 590 bash data/device/next/s15_call1.sh (the whole parity test first)
# Then issue 21 item 4 at delta 0.2 (s15_heat.txt, two cases at once, resumed over calls: its header), and
# the Fig. 6 batch (s15_batch.txt; regenerate it after each ingest):
#   ONLY_BATCH=1 [BATCH_FILE=data/device/next/s15_batch_gmg.txt] CALL_BUDGET=560 timeout 590 bash data/device/next/s15_call1.sh;
#   s15_batch_gmg.txt is the same list with gmg V + lag 10 (about 0.6x the
#   time), to use once s15_gmg.txt confirms V + lag (ingest those with --allow-preconditioner).
#   PROFILE=1 CALL_BUDGET=560 timeout 590 bash data/device/next/s15_call1.sh
set -uo pipefail
R=${OUT:-$PWD/device-out}; mkdir -p "$R"
export PERITHERM_DATA_DIR=$PWD/data
T0=$SECONDS
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee "$R/device.txt"
if [ -n "${PARITY:-}" ]; then  # the whole parity test (session 13: 100 s on an H200), with session 14's resume-counter check
  export LD_LIBRARY_PATH="$PWD/build-cuda-carry/libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  timeout -k 5 "${PARITY_TIMEOUT:-150}" build-cuda-carry/tests/test_cuda_parity > "$R/parity.log" 2>&1
  echo "parity rc=$?" | tee -a "$R/device.txt"; tail -3 "$R/parity.log"
fi
if [ -n "${ONLY_BATCH:-}" ]; then  # the Fig. 6 batch alone, JOBS=1 unless set
  BATCH_NAME=s15_batch_$(date +%H%M) JOBS=${JOBS:-1} BATCH_BUDGET=${CALL_BUDGET:-560} JOB_TIMEOUT=${JOB_TIMEOUT:-${CALL_BUDGET:-560}} \
    bash tests/gpu/device_batch.sh "${BATCH_FILE:-data/device/next/s15_batch.txt}" 2>&1 | tail -16
elif [ -z "${ONLY_FIG13:-}" ]; then
  FRESH=1 BATCH_NAME=s15_gmg JOBS=1 BATCH_BUDGET=280 JOB_TIMEOUT=200 \
    bash tests/gpu/device_batch.sh "${GMG_FILE:-data/device/next/s15_gmg.txt}" 2>&1 | tail -6
fi
if [ -n "${PROFILE:-}" ]; then  # where a gmg iteration's 1.17 ms go (tests/gpu/profile_gmg.sh; about 250 s at most)
  OUT=$R NCU_TIMEOUT=${NCU_TIMEOUT:-150} NSYS_TIMEOUT=${NSYS_TIMEOUT:-90} bash tests/gpu/profile_gmg.sh 2>&1 | tail -3
fi
left=$(( ${CALL_BUDGET:-560} - (SECONDS - T0) ))
echo "step 0 took $((SECONDS - T0)) s; Fig. 13 budget ${left} s" | tee -a "$R/device.txt"
if [ -z "${ONLY_BATCH:-}" ] && [ "$left" -gt 60 ]; then
  KEEP_CHECKPOINTS=${KEEP_CHECKPOINTS:-0} BATCH_NAME=s15_fig13_$(date +%H%M) JOBS=1 BATCH_BUDGET=$left JOB_TIMEOUT=$left \
    bash tests/gpu/device_batch.sh data/device/next/s15_fig13.txt 2>&1 | tail -6
fi
( cd "$R" && find . -maxdepth 1 -type f ! -name '*-ckpt.tgz.part-*' -printf '%P\n' > /tmp/s15_pack.txt &&
  tar czf /tmp/s15_call.tgz -T /tmp/s15_pack.txt && xargs rm -f < /tmp/s15_pack.txt && mv /tmp/s15_call.tgz . )
ls -la "$R"
