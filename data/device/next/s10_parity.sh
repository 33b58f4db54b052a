#!/usr/bin/env bash
# Session 10, call A (GPU machine, carry build-cuda-carry): the parity cases of
# the GPU gmg rigid-mode projection ([gmg]) and the verlet device time loop
# ([verlet]) only, short, so that a call taken back mid-way costs little.
#   PARITY_TIMEOUT=150 bash data/device/next/s10_parity.sh
#   PARITY_ALL=1 PARITY_TIMEOUT=300 timeout 330 bash data/device/next/s10_parity.sh   (every case)
# (session 10: also the weak_nodes criterion on the device, test "cuda weak_nodes ...")
set -uo pipefail
export PERITHERM_DATA_DIR=$PWD/data
export LD_LIBRARY_PATH=$PWD/build-cuda-carry/libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}
R=${OUT:-$PWD/device-out}; mkdir -p "$R"
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee "$R/device.txt"
strings build-cuda-carry/libs/libperitherm.so | grep -m1 -E '^@?[0-9a-f]{12}(-dirty)?$' | tr -d @ | sed 's/^/build commit /' | tee -a "$R/device.txt"
# PARITY_ALL=1 (session 19's first call): the whole parity test in one run instead of the three tags
# ("[cuda]" is every case's tag); its log is parity_cuda.log.gz
TAGS=("[verlet]" "[gmg]" "cuda weak_nodes on the device breaks exactly the CPU's bonds")
[ -n "${PARITY_ALL:-}" ] && TAGS=("[cuda]")
for tag in "${TAGS[@]}"; do
  t=$SECONDS
  name=$(echo "$tag" | tr -d "[]'" | cut -d' ' -f1-2 | tr ' ' _)
  timeout -k 5 "${PARITY_TIMEOUT:-150}" build-cuda-carry/tests/test_cuda_parity "$tag" > "$R/parity_$name.log" 2>&1
  echo "parity $tag: rc=$? in $((SECONDS - t)) s" | tee -a "$R/device.txt"
  tail -n 4 "$R/parity_$name.log"
  gzip -9 "$R/parity_$name.log"
done
