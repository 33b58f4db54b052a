#!/usr/bin/env bash
# Session 25, call 5: issue 15 item 8 with the current fast path: Fig. 5c (67,500 nodes, gmg V + lag 10,
# extrapolated: about 10 s a case alone) N at a time on the one GPU, N = 1, 2, 4, 8, each batch's wall
# and so the aggregate cases an hour; then N = 4 and 8 again under CUDA MPS (nvidia-cuda-mps-control:
# the processes' kernels may run at once instead of in time slices; a user daemon, stopped at the end;
# the device's settings untouched), where the machine has it.
#   CALL_BUDGET=420 timeout 435 bash data/device/next/s25_call5.sh
# Call 6 (fig13_delta0.2, 405,000 nodes: alone, then MPS N = 2 and 4):
#   DECK=f13 PLAN="n1:1:1 mps2:2:2 mps4:4:4" SEC=20 P=s25_c6 CALL_BUDGET=170 timeout 185 bash data/device/next/s25_call5.sh
set -uo pipefail
T0=$SECONDS
R=${OUT:-$PWD/device-out}; mkdir -p "$R"
export PERITHERM_DATA_DIR=$PWD/data
left() { echo $(( ${CALL_BUDGET:-420} - (SECONDS - T0) - 10 )); }
P=${P:-s25_c5}
DECK=${DECK:-f5c}
SEC=${SEC:-10}   # seconds a case alone (the gates and limits)
S=$R/${P}_summary.txt
nvidia-smi --query-gpu=name,driver_version,compute_mode --format=csv,noheader > "$S"
git_line=$(grep "^$DECK" data/device/next/s22_staging_ab.txt)
args=${git_line#* }
batch() {  # name N cases
  # gate: the cases one after another (no gain from sharing: session 5); limit: 30 % more
  local name=$1 n=$2 c=$3 need=$(( $3 * SEC * 21 / 20 + 10 )) lim=$(( $3 * SEC * 14 / 10 + 30 ))
  [ "$(left)" -ge "$need" ] || { echo "$name skipped ($(left) s left, needs $need)" | tee -a "$S"; return; }
  for i in $(seq 1 "$c"); do echo "${DECK}_$i $args"; done > /tmp/$name.txt
  local t0 t1
  t0=$(date +%s.%N)
  JOBS=$n FRESH=1 BATCH_BUDGET=$lim JOB_TIMEOUT=$lim BATCH_NAME=$name \
    timeout $(( lim + 15 )) bash tests/gpu/device_batch.sh /tmp/$name.txt > "$R/$name.out" 2>&1
  t1=$(date +%s.%N)
  awk -v n="$n" -v c="$c" -v a="$t0" -v b="$t1" -v nm="$name" \
    'BEGIN{w=b-a; printf "%s N=%d cases=%d batch_wall=%.1f s -> %.0f cases/h\n", nm, n, c, w, 3600*c/w}' | tee -a "$S"
}
PLAN=${PLAN:-n1:1:2 n2:2:2 n4:4:4 n8:8:8 mps4:4:4 mps8:8:8 mps1:1:2}   # name:N:cases, the mps* under MPS
mps_on=""
for b in $PLAN; do
  IFS=: read -r nm n c <<< "$b"
  if [[ $nm == mps* ]] && [ -z "$mps_on" ]; then
    if ! command -v nvidia-cuda-mps-control >/dev/null 2>&1; then echo "no nvidia-cuda-mps-control on this machine" | tee -a "$S"; break; fi
    export CUDA_MPS_PIPE_DIRECTORY=/tmp/s25_mps_pipe CUDA_MPS_LOG_DIRECTORY=/tmp/s25_mps_log
    mkdir -p "$CUDA_MPS_PIPE_DIRECTORY" "$CUDA_MPS_LOG_DIRECTORY"
    nvidia-cuda-mps-control -d || { echo "MPS daemon did not start" | tee -a "$S"; break; }
    sleep 1; mps_on=1; echo "MPS daemon started" | tee -a "$S"
  fi
  batch ${P}_$nm "$n" "$c"
done
if [ -n "$mps_on" ]; then
  echo quit | nvidia-cuda-mps-control; sleep 1
  cp "$CUDA_MPS_LOG_DIRECTORY"/*.log "$R/" 2>/dev/null
fi
cat "$S"
# one tgz with everything but the first case's results of N = 1 and of MPS N = 8 (to compare)
( cd "$R" && mkdir -p keep && for f in ${P}_n1-h5.tgz ${P}_mps8-h5.tgz ${P}_n8-h5.tgz ${P}_mps4-h5.tgz; do [ -f "$f" ] && mv "$f" keep/; done
  rm -f ./*-h5.tgz && find . -maxdepth 1 -type f -printf '%P\n' > /tmp/s25_pack.txt &&
  tar czf /tmp/$P.tgz -T /tmp/s25_pack.txt && xargs rm -f < /tmp/s25_pack.txt && mv /tmp/$P.tgz . ; mv keep/* . 2>/dev/null; rmdir keep )
ls -la "$R"
