#!/usr/bin/env bash
# Planned in session 25; first run in session 26 (call 1: no case completed, the cases ran 16 threads each;
# fixed in 5e67fb0). The whole Fig. 6 grid (6 speeds x 14 widths, delta 0.2 mm) with the fast
# path (gmg V + lag 10, extrapolated) as one `peritherm sweep -j 8 --mps` on one H100: the first run of
# `sweep --mps` (framework/app/sweep_mps.cpp) on a GPU, and one consistent Fig. 6 of the current code, to be
# compared class by class with data/fig6/sweep.csv (the rules of docs/validation.md, "Pre-registered: Fig. 6
# points with the GPU multigrid"). At fig13_delta0.2's 415 cases an hour under MPS (session 25 call 7) the 84
# cases take about 12-15 minutes: two calls. What comes back (8 files at most): sweep.log (with the device
# line), fig6_s26_meta.tgz (sweep.csv, the MPS daemon's log) and one fig6_s26_vSPEED.tgz a speed (its case
# folders less the checkpoints: damage-only results); put them in the working tree and pass SWEEP_TGZ="the
# tgz files" to the next call: the sweep skips the completed cases and runs the cut ones from the start.
#   SWEEP_LIMIT=520 timeout 560 bash data/device/next/s26_fig6_mps.sh
#   SWEEP_TGZ="$(ls data/device/session26/call2/*.tgz)" SWEEP_LIMIT=520 timeout 560 bash data/device/next/s26_fig6_mps.sh
set -uo pipefail
R=${OUT:-$PWD/device-out}; mkdir -p "$R"
export PERITHERM_DATA_DIR=$PWD/data
export LD_LIBRARY_PATH=$PWD/build-cuda-carry/libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}
S=/tmp/fig6_s26
mkdir -p "$S"
for t in ${SWEEP_TGZ:-}; do [ -f "$t" ] && tar xzf "$t" -C "$S"; done
ls "$S/cases" 2>/dev/null | wc -l | sed 's/^/case folders restored: /'
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee "$R/device.txt"
strings build-cuda-carry/libs/libperitherm.so | grep -m1 -E '^@?[0-9a-f]{12}(-dirty)?$' | tr -d @ | sed 's/^/build commit /' | tee -a "$R/device.txt"
timeout -s TERM "${SWEEP_LIMIT:-520}" build-cuda-carry/bin/peritherm sweep inputs/paper/fig6_phase_diagram.yaml \
  -j 8 --mps --set execution.backend=cuda --set solver.type=linear_pcg --set solver.preconditioner=gmg \
  --set solver.gmg_cycle=1 --set solver.gmg_lag=10 --set run.warm_start=extrapolate --set run.output_every=0 \
  --set 'output.fields=[damage]' \
  --grid "cold_front.speed=0.05 mm/s,0.1 mm/s,0.2 mm/s,0.3 mm/s,0.4 mm/s,0.5 mm/s" \
  --grid "domain.width=5 mm,6 mm,7 mm,8 mm,9 mm,10 mm,11 mm,12 mm,13 mm,14 mm,15 mm,16 mm,17 mm,18 mm" \
  -o "$S" > "$R/sweep.log" 2>&1
echo "sweep rc=$?" | tee -a "$R/device.txt"
tail -5 "$R/sweep.log"
cat "$R/device.txt" >> "$R/sweep.log"; rm -f "$R/device.txt"
(cd "$S" && tar czf "$R/fig6_s26_meta.tgz" sweep.csv mps_log 2>/dev/null)
for v in 0.05 0.1 0.2 0.3 0.4 0.5; do
  (cd "$S" && ls -d cases/speed=${v}_mm_s__* >/dev/null 2>&1 && \
    tar czf "$R/fig6_s26_v$v.tgz" --exclude='*.checkpoint.h5' --exclude='*.lock' cases/speed=${v}_mm_s__*)
done
ls -la "$R"
