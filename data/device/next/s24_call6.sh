#!/usr/bin/env bash
# Session 24, call 6: the one-block gmg tail's threshold on Fig. 5c (call 5: gmg_tail 1024, levels of 850,
# 102 and 12 nodes in one block, was 0.4 s slower than without): gmg_tail 0 and 128 alternately, three times
# each, the same binary (call 5's, 2b13979 + the tail).
#   timeout 200 bash data/device/next/s24_call6.sh
set -uo pipefail
R=${OUT:-$PWD/device-out}; mkdir -p "$R"
export PERITHERM_DATA_DIR=$PWD/data
for i in 1 2 3; do
  for t in 0 128; do
    grep "^f5c_tail$t " data/device/next/s24_tail.txt > /tmp/s24_t$t.txt
    FRESH=1 JOBS=1 BATCH_BUDGET=50 JOB_TIMEOUT=30 BATCH_NAME=s24_c6_t${t}_$i timeout 55 bash tests/gpu/device_batch.sh /tmp/s24_t$t.txt | grep -A1 '^case'
  done
done
( cd "$R" && rm -f s24_c6_*-h5.tgz && find . -maxdepth 1 -type f -printf '%P\n' > /tmp/s24_pack.txt &&
  tar czf /tmp/s24_c6.tgz -T /tmp/s24_pack.txt && xargs rm -f < /tmp/s24_pack.txt && mv /tmp/s24_c6.tgz . )
