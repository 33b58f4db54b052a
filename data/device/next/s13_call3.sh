#!/usr/bin/env bash
# Session 13, call 3: D1's second case (v 0.05, w 15 mm, Eq. A1) again, with a longer limit
# (call 2 cut it at step 1301 of 1600 after 184 s: ncg fallbacks in its crack phase), and its
# checkpoint brought back if it is cut again.
#   timeout 470 bash data/device/next/s13_call3.sh
set -uo pipefail
R=${OUT:-$PWD/device-out}; mkdir -p "$R"
export PERITHERM_DATA_DIR=$PWD/data
grep -B1 "^d1_a1_v0.05_w15 " data/device/next/s13_d1.txt > /tmp/d1b.txt
KEEP_CHECKPOINTS=1 BATCH_NAME=s13_d1c JOBS=1 BATCH_BUDGET=450 JOB_TIMEOUT=440 bash tests/gpu/device_batch.sh /tmp/d1b.txt 2>&1 | tail -5
ls -la "$R"
