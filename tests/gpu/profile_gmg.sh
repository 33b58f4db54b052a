#!/usr/bin/env bash
# On the GPU machine: where one PCG iteration with the GPU multigrid spends its time (issue 15 items 3, 5:
# session 14 measured 1.17 ms an iteration for the W-cycle at 405,000 nodes, 0.61 ms for the V-cycle,
# 0.114 ms for block-Jacobi, and could not say which level or kernel holds it).
#   bash tests/gpu/profile_gmg.sh           # writes $OUT/gmg_ncu.csv, $OUT/gmg_nsys.txt (where the tools exist)
# Then on the workstation: /usr/bin/python3 docs/scripts/gmg_profile.py OUT/gmg_ncu.csv
# The run: Fig. 6 v 0.2, w 15 mm (405,000 nodes; DECK=fig5c: Fig. 5c, 67,500), gmg_lag 10 and the extrapolated
# warm start as the table's rows (since session 24), the first STEPS steps (default 30; the crack starts
# later, so these are the elastic solves), gmg with CYCLE (2 = W, default; 1 = V).
# ncu: one kernel at a time (--graph-profiling node: the kernels inside the PCG's CUDA graphs), the
# duration and grid size of LAUNCHES kernels (default 700: about two W-cycle iterations and a half)
# after SKIP (default 3000: past the first solves' set-up); the grid size names the level.
# nsys (if installed): the whole run's kernel table (instances, total time), graphs traced per node.
set -uo pipefail
BUILD=${BUILD:-build-cuda-carry}
export LD_LIBRARY_PATH="$(pwd)/$BUILD/libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export PERITHERM_DATA_DIR=${PERITHERM_DATA_DIR:-$(pwd)/data}
OUT=${OUT:-./device-out}; mkdir -p "$OUT"
STEPS=${STEPS:-30} CYCLE=${CYCLE:-2} SKIP=${SKIP:-3000} LAUNCHES=${LAUNCHES:-700}
# --set execution.backend=cuda: the deck has no execution section (backend cpu), and without it session 23's
# two runs of this script ran on the host's CPU: ncu "No kernels were profiled", the run as fast as without ncu
# DECK=fig5c (session 24): Fig. 5c's 67,500 nodes (inputs/paper/fig5c_tgap181.yaml) instead, where the
# iteration costs 0.20 ms for a sixth of the nodes (0.55 ms at 405,000)
if [ "${DECK:-fig6}" = fig5c ]; then
  RUN=("$BUILD/bin/peritherm" run inputs/paper/fig5c_tgap181.yaml --set execution.backend=cuda)
else
  RUN=("$BUILD/bin/peritherm" run inputs/paper/fig6_phase_diagram.yaml --set execution.backend=cuda
       --set cold_front.speed=0.2mm/s --set domain.width=15mm)
fi
RUN+=(--set solver.type=linear_pcg --set solver.preconditioner=gmg
     --set solver.gmg_cycle="$CYCLE" --set solver.gmg_lag=10 --set run.warm_start=extrapolate --set run.steps="$STEPS"
     --set run.output_every=0 --set output.fields=[damage] --set run.checkpoint_every=0)
NCU=$(command -v ncu || ls /usr/local/cuda/bin/ncu 2>/dev/null)
if [ -n "$NCU" ]; then
  "$NCU" --version > "$OUT/gmg_ncu_version.txt" 2>&1
  timeout -k 5 "${NCU_TIMEOUT:-200}" "$NCU" --csv --graph-profiling node --kernel-name regex:'^k_' \
    --launch-skip "$SKIP" --launch-count "$LAUNCHES" --metrics gpu__time_duration.sum,launch__grid_size \
    "${RUN[@]}" -o /tmp/profile_gmg_ncu > "$OUT/gmg_ncu.csv" 2> "$OUT/gmg_ncu.log"
  echo "ncu rc=$?" >> "$OUT/gmg_ncu.log"
else
  echo "no ncu on this machine" > "$OUT/gmg_ncu.log"
fi
NSYS=$(command -v nsys || ls /usr/local/cuda/bin/nsys /opt/nvidia/nsight-systems/*/bin/nsys 2>/dev/null | head -1)
if [ -n "$NSYS" ]; then
  timeout -k 5 "${NSYS_TIMEOUT:-120}" "$NSYS" profile -t cuda --cuda-graph-trace=node --stats=true --force-overwrite true \
    -o /tmp/profile_gmg "${RUN[@]}" -o /tmp/profile_gmg_nsys > "$OUT/gmg_nsys.txt" 2>&1
  echo "nsys rc=$?" >> "$OUT/gmg_nsys.txt"
else
  echo "no nsys on this machine" > "$OUT/gmg_nsys.txt"
fi
ls -la "$OUT"
