#!/usr/bin/env bash
# Session 25, call 2: the gmg lanes (three lanes a coarse node, two a fine node at 67,500 nodes; the fine
# level's stiffness staged in shared memory) against 7b1b8a3 (build-cuda-carry/baseline) in the same call:
# 1. the whole parity test; 2. Fig. 5c and fig13_delta0.2 (gmg V + lag 10, extrapolated) with the new
# binary, the baseline and the new binary with gmg_fine_lanes 1, alternately (SEQ: deck:variant:i;
# variant n = new (auto lanes), b = baseline, l1 = new with gmg_fine_lanes 1, l2 = new with 2).
#   PREFIX=s25_c2 CALL_BUDGET=330 timeout 345 bash data/device/next/s25_call2.sh
set -uo pipefail
T0=$SECONDS
R=${OUT:-$PWD/device-out}; mkdir -p "$R"
export PERITHERM_DATA_DIR=$PWD/data
left() { echo $(( ${CALL_BUDGET:-330} - (SECONDS - T0) - 5 )); }
if [ -z "${NO_PARITY:-}" ]; then
  PARITY_ALL=1 PARITY_TIMEOUT=${PARITY_TIMEOUT:-120} timeout $(( ${PARITY_TIMEOUT:-120} + 10 )) bash data/device/next/s10_parity.sh
fi
P=${PREFIX:-s25_c2}
for job in ${SEQ:-f5c:n:1 f5c:b:1 f5c:l1:1 f13:n:1 f13:b:1 f13:l2:1 f5c:n:2 f5c:b:2}; do
  IFS=: read -r deck var i <<< "$job"
  l=$(left); [ "$l" -ge 60 ] || break
  grep "^$deck" data/device/next/s22_staging_ab.txt > /tmp/s25_job.txt
  b=""; case $var in
    b) b=1 ;;
    l1) sed -i 's/$/ --set solver.gmg_fine_lanes=1/' /tmp/s25_job.txt ;;
    l2) sed -i 's/$/ --set solver.gmg_fine_lanes=2/' /tmp/s25_job.txt ;;
  esac
  BASELINE=$b FRESH=1 JOBS=1 BATCH_BUDGET=60 JOB_TIMEOUT=45 BATCH_NAME=${P}_${deck}_$var$i \
    timeout 65 bash tests/gpu/device_batch.sh /tmp/s25_job.txt | grep -A1 '^case'
done
( cd "$R" && rm -f ${P}_*2-h5.tgz ${P}_*_l[12]*-h5.tgz &&
  find . -maxdepth 1 -type f ! -name '*-h5.tgz' -printf '%P\n' > /tmp/s25_pack.txt &&
  tar czf /tmp/$P.tgz -T /tmp/s25_pack.txt && xargs rm -f < /tmp/s25_pack.txt && mv /tmp/$P.tgz . )
ls -la "$R"
