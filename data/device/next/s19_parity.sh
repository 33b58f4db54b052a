#!/usr/bin/env bash
# Session 19, call 1 (GPU machine, carry build-cuda-carry built at main's head): the whole parity test,
# first of the session, because session 18's GPU code has never run: the CUDA linear_pcg's backtracking
# (case "cuda linear_pcg halves failed corrections as the CPU does") and the rigid-body projection for
# block_jacobi (case "cuda linear_pcg gmg and block_jacobi on a plate with no fixed node ...").
#   PARITY_TIMEOUT=300 timeout 330 bash data/device/next/s19_parity.sh
set -uo pipefail
export PERITHERM_DATA_DIR=$PWD/data
export LD_LIBRARY_PATH=$PWD/build-cuda-carry/libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}
R=${OUT:-$PWD/device-out}; mkdir -p "$R"
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee "$R/device.txt"
strings build-cuda-carry/libs/libperitherm.so | grep -m1 -E '^@?[0-9a-f]{12}(-dirty)?$' | tr -d @ | sed 's/^/build commit /' | tee -a "$R/device.txt"
t=$SECONDS
timeout -k 5 "${PARITY_TIMEOUT:-300}" build-cuda-carry/tests/test_cuda_parity -s --durations yes > "$R/parity.log" 2>&1
echo "parity (all cases): rc=$? in $((SECONDS - t)) s" | tee -a "$R/device.txt"
grep -E "halves|turned by|no fixed node" "$R/parity.log" | tail -n 20
tail -n 6 "$R/parity.log"
gzip -9 "$R/parity.log"
