#!/usr/bin/env bash
# Session 25, call 3: the multigrid's coarse lanes and level 0's staged stiffness (call 2's binary less
# the two fine lanes) against 7b1b8a3 (build-cuda-carry/baseline) on an H100: 1. the whole parity test;
# 2. Fig. 5c and fig13_delta0.2 (gmg V + lag 10, extrapolated), new and baseline alternately;
# 3. the gmg profile of Fig. 5c (tests/gpu/profile_gmg.sh) with the new binary, if time is left.
#   PREFIX=s25_c3 CALL_BUDGET=330 timeout 345 bash data/device/next/s25_call3.sh
set -uo pipefail
T0=$SECONDS
R=${OUT:-$PWD/device-out}; mkdir -p "$R"
export PERITHERM_DATA_DIR=$PWD/data
left() { echo $(( ${CALL_BUDGET:-330} - (SECONDS - T0) - 5 )); }
PARITY_ALL=1 PARITY_TIMEOUT=${PARITY_TIMEOUT:-120} timeout $(( ${PARITY_TIMEOUT:-120} + 10 )) bash data/device/next/s10_parity.sh
P=${PREFIX:-s25_c3}
for job in ${SEQ:-f5c:n:1 f5c:b:1 f13:n:1 f13:b:1 f5c:n:2 f5c:b:2 f13:n:2 f13:b:2}; do
  IFS=: read -r deck var i <<< "$job"
  l=$(left); [ "$l" -ge 60 ] || break
  grep "^$deck" data/device/next/s22_staging_ab.txt > /tmp/s25_job.txt
  b=""; [ "$var" = b ] && b=1
  BASELINE=$b FRESH=1 JOBS=1 BATCH_BUDGET=60 JOB_TIMEOUT=45 BATCH_NAME=${P}_${deck}_$var$i \
    timeout 65 bash tests/gpu/device_batch.sh /tmp/s25_job.txt | grep -A1 '^case'
done
l=$(left)
if [ "$l" -ge 45 ] && [ -z "${NO_PROFILE:-}" ]; then
  mkdir -p "$R/prof"
  OUT="$R/prof" DECK=fig5c CYCLE=1 STEPS=30 NCU_TIMEOUT=$(( l - 15 )) NSYS_TIMEOUT=5 timeout $(( l - 5 )) \
    bash tests/gpu/profile_gmg.sh > "$R/prof/profile.log" 2>&1
  [ -f "$R/prof/gmg_ncu.csv" ] && /usr/bin/python3 docs/scripts/gmg_profile.py "$R/prof/gmg_ncu.csv" 2>/dev/null | head -40
fi
( cd "$R" && rm -f ${P}_*2-h5.tgz &&
  find . -type f ! -name '*-h5.tgz' -printf '%P\n' > /tmp/s25_pack.txt &&
  tar czf /tmp/$P.tgz -T /tmp/s25_pack.txt && xargs rm -f < /tmp/s25_pack.txt && mv /tmp/$P.tgz . )
ls -la "$R"
