#!/usr/bin/env bash
# Session 23, second call: the changed-words copies of the failure round (bond bits and damage to the host:
# only the words that changed; ChangedCopy, pmb_cuda_impl.cuh) and the threaded damaged-node scan of the
# per-step tip search, in build-cuda-carry; main's d4b1f12 (the staging change) as build-cuda-carry/baseline.
# 1. the whole parity test (with the new case "cuda changed-words copy to the host is exact");
# 2. fig13_delta0.2 gmg V + lag 10 extrapolated, new and baseline alternately, twice; Fig. 5c once each;
# 3. on what is left (>= 100 s): the gmg profile (V-cycle) with profile_gmg.sh's unanchored kernel filter.
#   CALL_BUDGET=540 timeout 555 bash data/device/next/s23_call2.sh
set -uo pipefail
T0=$SECONDS
R=${OUT:-$PWD/device-out}; mkdir -p "$R"
export PERITHERM_DATA_DIR=$PWD/data
left() { echo $(( ${CALL_BUDGET:-540} - (SECONDS - T0) - 5 )); }
PARITY_ALL=1 PARITY_TIMEOUT=${PARITY_TIMEOUT:-120} timeout $(( ${PARITY_TIMEOUT:-120} + 10 )) bash data/device/next/s10_parity.sh
ok=0; grep -q 'parity \[cuda\]: rc=0 ' "$R/device.txt" && ok=1
echo "s23_call2: parity passed=$ok"
grep '^f13' data/device/next/s22_staging_ab.txt > /tmp/s23_f13.txt
grep '^f5c' data/device/next/s22_staging_ab.txt > /tmp/s23_f5c.txt
for i in 1 2; do
  for b in "" 1; do
    l=$(left); [ "$l" -ge 60 ] || break 2
    n=new; [ -n "$b" ] && n=base
    BASELINE=$b FRESH=1 JOBS=1 BATCH_BUDGET=55 JOB_TIMEOUT=45 BATCH_NAME=s23_c2_f13_$n$i \
      timeout 60 bash tests/gpu/device_batch.sh /tmp/s23_f13.txt | grep -A1 '^case'
  done
done
for b in "" 1; do
  l=$(left); [ "$l" -ge 40 ] || break
  n=new; [ -n "$b" ] && n=base
  BASELINE=$b FRESH=1 JOBS=1 BATCH_BUDGET=35 JOB_TIMEOUT=28 BATCH_NAME=s23_c2_f5c_$n \
    timeout 40 bash tests/gpu/device_batch.sh /tmp/s23_f5c.txt | grep -A1 '^case'
done
l=$(( $(left) - 20 ))
if [ "$l" -ge 100 ]; then
  echo "s23_call2: gmg profile with ${l} s"
  OUT=$R CYCLE=1 NCU_TIMEOUT=$(( l * 7 / 10 )) NSYS_TIMEOUT=$(( l * 2 / 10 )) bash tests/gpu/profile_gmg.sh 2>&1 | tail -3
fi
# at most 8 files come back: all but the result files (NAME-h5.tgz) in one; the h5 of the first pair only
( cd "$R" && rm -f s23_c2_f13_new2-h5.tgz s23_c2_f13_base2-h5.tgz &&
  find . -maxdepth 1 -type f ! -name '*-h5.tgz' -printf '%P\n' > /tmp/s23_pack.txt &&
  tar czf /tmp/s23_c2.tgz -T /tmp/s23_pack.txt && xargs rm -f < /tmp/s23_pack.txt && mv /tmp/s23_c2.tgz . )
