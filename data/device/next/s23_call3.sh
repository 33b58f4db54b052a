#!/usr/bin/env bash
# Session 23, third call: as s23_call2.sh after its parity failure (the new case's own upload ran in another
# stream than the copy's shadow update and could be overtaken by it; now in the same stream, and a whole copy
# waits for the shadow): 1. the whole parity test; 2. fig13_delta0.2 and Fig. 5c (gmg V + lag 10, extrapolated)
# with the new binary and the baseline (d4b1f12) alternately: f13 once, f5c twice.
#   CALL_BUDGET=400 timeout 415 bash data/device/next/s23_call3.sh
# Call 8 (6d68620 against d4b1f12: also the threaded temperature check of pmb prepare):
#   PREFIX=s23_c4 SEQ="f13:1 f13:2 f5c:1" CALL_BUDGET=300 timeout 315 bash data/device/next/s23_call3.sh
set -uo pipefail
T0=$SECONDS
R=${OUT:-$PWD/device-out}; mkdir -p "$R"
export PERITHERM_DATA_DIR=$PWD/data
left() { echo $(( ${CALL_BUDGET:-400} - (SECONDS - T0) - 5 )); }
PARITY_ALL=1 PARITY_TIMEOUT=${PARITY_TIMEOUT:-120} timeout $(( ${PARITY_TIMEOUT:-120} + 10 )) bash data/device/next/s10_parity.sh
grep '^f13' data/device/next/s22_staging_ab.txt > /tmp/s23_f13.txt
grep '^f5c' data/device/next/s22_staging_ab.txt > /tmp/s23_f5c.txt
P=${PREFIX:-s23_c3}
for job in ${SEQ:-f13:1 f5c:1 f5c:2}; do
  deck=${job%%:*} i=${job##*:}
  for b in "" 1; do
    l=$(left); [ "$l" -ge 70 ] || break 2
    n=new; [ -n "$b" ] && n=base
    BASELINE=$b FRESH=1 JOBS=1 BATCH_BUDGET=60 JOB_TIMEOUT=45 BATCH_NAME=${P}_${deck}_$n$i \
      timeout 65 bash tests/gpu/device_batch.sh /tmp/s23_$deck.txt | grep -A1 '^case'
  done
done
( cd "$R" && rm -f ${P}_*2-h5.tgz &&
  find . -maxdepth 1 -type f ! -name '*-h5.tgz' -printf '%P\n' > /tmp/s23_pack.txt &&
  tar czf /tmp/$P.tgz -T /tmp/s23_pack.txt && xargs rm -f < /tmp/s23_pack.txt && mv /tmp/$P.tgz . )
