#!/usr/bin/env bash
# Session 13, call 2 (the machine of call 1, warm): D1's second case (v 0.05, w 15 mm, Eq. A1),
# which call 1's budget skipped, then the Fig. 6 batch with what is left.
#   CALL_BUDGET=560 timeout 590 bash data/device/next/s13_call2.sh
set -uo pipefail
R=${OUT:-$PWD/device-out}; mkdir -p "$R"
export PERITHERM_DATA_DIR=$PWD/data
T0=$SECONDS
grep -B1 -A0 "^d1_a1_v0.05_w15 " data/device/next/s13_d1.txt > /tmp/d1b.txt
BATCH_NAME=s13_d1b JOBS=1 BATCH_BUDGET=200 JOB_TIMEOUT=190 bash tests/gpu/device_batch.sh /tmp/d1b.txt 2>&1 | tail -4
left=$(( ${CALL_BUDGET:-560} - (SECONDS - T0) ))
BATCH_NAME=s13_batch_$(date +%H%M) JOBS=1 BATCH_BUDGET=$left JOB_TIMEOUT=300 \
  bash tests/gpu/device_batch.sh data/device/next/s13_batch.txt 2>&1 | tail -16
( cd "$R" && tar czf /tmp/s13_call.tgz . && rm -f ./* && mv /tmp/s13_call.tgz . )
ls -la "$R"
