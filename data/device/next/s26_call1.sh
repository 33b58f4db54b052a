#!/usr/bin/env bash
# Session 26, call 1 (GPU machine, carry build-cuda-carry of 8d6da4e = 68ada7d's code): the whole parity test
# first (68ada7d's gmg kernels had never run on a GPU), then, only if it passes, the Fig. 6 grid as one
# `peritherm sweep -j 8 --mps` (data/device/next/s26_fig6_mps.sh) in the time left of CALL_BUDGET.
#   CALL_BUDGET=560 timeout 580 bash data/device/next/s26_call1.sh
set -uo pipefail
R=${OUT:-$PWD/device-out}; mkdir -p "$R"
B=${CALL_BUDGET:-560}
PARITY_ALL=1 PARITY_TIMEOUT=200 bash data/device/next/s10_parity.sh
if grep -q 'parity \[cuda\]: rc=0' "$R/device.txt"; then
  left=$((B - SECONDS - 25))
  echo "sweep limit ${left}s" | tee -a "$R/device.txt"
  [ "$left" -gt 60 ] && SWEEP_LIMIT=$left bash data/device/next/s26_fig6_mps.sh
else
  echo "parity failed: no sweep" | tee -a "$R/device.txt"
fi
