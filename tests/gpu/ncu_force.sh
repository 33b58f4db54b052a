#!/usr/bin/env bash
# On the GPU machine: Nsight Compute metrics of the force pass at 405,000 nodes (issue 15 item 6:
# a measured roofline and instruction counts). Binaries as for device_run.sh.
#   bash tests/gpu/ncu_force.sh        # writes $OUT/ncu_force.txt (and bench.txt)
set -uo pipefail
BUILD=${BUILD:-build-cuda-carry}
export LD_LIBRARY_PATH="$(pwd)/$BUILD/libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
OUT=${OUT:-./device-out}; mkdir -p "$OUT"
NCU=$(command -v ncu || ls /usr/local/cuda/bin/ncu 2>/dev/null)
[ -n "$NCU" ] || { echo "no ncu on this machine" | tee "$OUT/ncu_force.txt"; exit 0; }
"$NCU" --version > "$OUT/ncu_force.txt" 2>&1
timeout -k 5 ${NCU_TIMEOUT:-150} "$NCU" --kernel-name regex:force_kernel --launch-skip 2 --launch-count 4 \
  --section SpeedOfLight --section SpeedOfLight_RooflineChart --section ComputeWorkloadAnalysis \
  --section InstructionStats --section SchedulerStats --section WarpStateStats --section MemoryWorkloadAnalysis \
  --section Occupancy --section LaunchStats \
  "$BUILD/bin/bench_cuda" --no-cpu --reps 2 --iters 2 >> "$OUT/ncu_force.txt" 2>&1
echo "ncu rc=$?" >> "$OUT/ncu_force.txt"
