#!/usr/bin/env bash
# On the GPU machine: run a list of decks on the cuda backend, JOBS at a time on
# the one GPU (several cases per GPU, issue "GPU step cycle" item 8), each under
# `timeout`, with the GPU's utilisation sampled every 2 s. Binaries as for
# device_run.sh (build-cuda-carry/ from tests/gpu/prepare_device_build.sh).
#   JOBS=4 BATCH_BUDGET=540 bash tests/gpu/device_batch.sh JOBFILE
# JOBFILE: one case a line, `label deck [run arguments...]` (# starts a comment);
# every case gets `--set execution.backend=cuda` first, so its own --set wins.
# What comes back ($OUT, default ./device-out): NAME.tgz with every case's log,
# summary and resolved deck, the GPU samples and a table (NAME = JOBFILE's base
# name), and NAME-h5.tgz with the result files when they fit in 15 MiB
# (ask for small ones: --set run.output_every=0 --set 'output.fields=[damage]').
# The batch ends within BATCH_BUDGET seconds (default 540): a case that would
# start with less than 30 s left is skipped, and each case's limit is what is
# left (less 15 s for packing), JOB_TIMEOUT at most (default 420). A case whose
# comment line above it gives an estimate ("est 146 s", as paper_ensemble.py jobs
# writes) is skipped when est x JOBS x EST_MARGIN (default 1.15) exceeds what is
# left, so that the budget goes to cases that can finish (session 12 lost 410 of
# 1,600 s to cases cut by the budget); a later, shorter case may still run.
# BASELINE=1 runs build-cuda-carry/baseline/peritherm instead (another commit's
# binary, tests/gpu/prepare_baseline.sh) for a baseline rerun in the same call;
# BASELINE=NAME the one in build-cuda-carry/NAME (prepare_baseline.sh COMMIT NAME);
# BATCH_NAME names the result files (default: JOBFILE's base name).
# Cases cut by their limit go on in the next call: each case runs in its own folder,
# RUN_DIR/cases/LABEL.KEY (KEY: a hash of the executable, the backend, the deck and the
# arguments), which stays on the machine while it is warm; a later batch with the same case
# continues it from its checkpoint (`--resume`), and one that completed there is not run again:
# its results are packed as they are (session 13: a case cut twice, 620 s of device time).
# FRESH=1 (benchmarks, A/B): every case from step 0, whatever ran before.
# Host threads: with JOBS > 1 every case gets `--set execution.threads=T` (T = the machine's
# cores / JOBS, at least 1; THREADS=T to choose) before its own arguments, so that the cases'
# host phases (pd_heat's CVODE, the failure criteria on the host) do not oversubscribe the cores:
# session 20's heat pair ran JOBS=2 with 16 threads each on 16 cores, its heat solve 98 % of the wall.
set -uo pipefail
[ $# -eq 1 ] && [ -f "$1" ] || { echo "usage: JOBS=N bash tests/gpu/device_batch.sh JOBFILE" >&2; exit 2; }
JOBFILE=$1
NAME=${BATCH_NAME:-$(basename "$JOBFILE" .txt)}
ROOT=$(pwd)
BUILD=${BUILD:-}
if [ -z "$BUILD" ]; then
  if [ -d build-cuda-carry ]; then BUILD=build-cuda-carry; else BUILD=build-cuda; fi
fi
if [ -z "${APP:-}" ]; then
  APP=$ROOT/$BUILD/bin/peritherm
  export LD_LIBRARY_PATH="$ROOT/$BUILD/libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
fi   # APP=...: another executable with its own libraries (the test of this script: the CPU build's,
     # which the carry's older libperitherm.so must not shadow)
# the data files (thermal profiles) from this checkout: a baseline binary built in /tmp (prepare_baseline.sh)
# looks for them in its own source tree, which the GPU machine lacks (session 23 call 1: its fig13 case
# stopped at once, "profile file ... not found")
export PERITHERM_DATA_DIR=${PERITHERM_DATA_DIR:-$ROOT/data}
if [ -n "${BASELINE:-}" ]; then
  BDIR=baseline; [ "$BASELINE" != 1 ] && BDIR=$BASELINE   # BASELINE=NAME: prepare_baseline.sh COMMIT NAME
  [ -x "$ROOT/$BUILD/$BDIR/peritherm" ] || { echo "BASELINE=$BASELINE: no $BUILD/$BDIR/peritherm (tests/gpu/prepare_baseline.sh)" >&2; exit 2; }
  export LD_LIBRARY_PATH="$ROOT/$BUILD/$BDIR:$LD_LIBRARY_PATH"
  APP="$ROOT/$BUILD/$BDIR/peritherm"
fi
JOBS=${JOBS:-1}
THREAD_ARGS=()
if [ -n "${THREADS:-}" ]; then
  THREAD_ARGS=(--set execution.threads="$THREADS")
elif [ "$JOBS" -gt 1 ]; then
  tpj=$(( $(nproc) / JOBS )); [ "$tpj" -ge 1 ] || tpj=1
  THREAD_ARGS=(--set execution.threads="$tpj")
fi
EST_MARGIN=${EST_MARGIN:-1.15}
BACKEND=${BACKEND:-cuda}   # BACKEND=cpu: the same batch on a CPU build (for testing this script)
BATCH_BUDGET=${BATCH_BUDGET:-540}
JOB_TIMEOUT=${JOB_TIMEOUT:-420}
RESULT_OUT=${OUT:-$ROOT/device-out}
WORK=${WORK_OUT:-/tmp/peritherm-batch}/$NAME
RUN_ROOT=${RUN_DIR:-/tmp/peritherm-batch-runs}
RUNS=$RUN_ROOT/$NAME   # this batch's cases: links to their folders under $RUN_ROOT/cases
rm -rf "$WORK" "$RUNS"; mkdir -p "$WORK" "$RUNS" "$RUN_ROOT/cases" "$RESULT_OUT"
T0=$SECONDS
echo "=== batch $NAME: JOBS=$JOBS BATCH_BUDGET=${BATCH_BUDGET}s on $(nvidia-smi --query-gpu=name --format=csv,noheader 2>/dev/null | head -1)"
# the samplers only where nvidia-smi exists: one that exits at once would end the `wait -n` below
# early and start the next case beside the running one
SMI="" SMI2=""
if command -v nvidia-smi >/dev/null 2>&1; then
  nvidia-smi --query-gpu=timestamp,utilization.gpu,memory.used --format=csv -l 2 > "$WORK/gpu_samples.csv" 2>/dev/null &
  SMI=$!
  nvidia-smi --query-compute-apps=timestamp,pid,used_memory --format=csv -l 5 > "$WORK/gpu_apps.csv" 2>/dev/null &
  SMI2=$!
fi

run_case() {  # label deck args...
  local label=$1 deck=$2; shift 2
  local left=$((BATCH_BUDGET - (SECONDS - T0) - 15))
  if [ "$left" -lt 30 ]; then echo "$label skipped (${left}s left)" > "$WORK/$label.log"; echo "skip" > "$WORK/$label.rc"; return; fi
  if [ -n "${CASE_EST:-}" ] && awk -v e="$CASE_EST" -v j="$JOBS" -v m="$EST_MARGIN" -v l="$left" 'BEGIN{exit !(e*j*m > l)}'; then
    echo "$label skipped (estimate ${CASE_EST} s x ${JOBS} x ${EST_MARGIN} > ${left} s left)" | tee "$WORK/$label.log"
    echo "skip" > "$WORK/$label.rc"; return
  fi
  local tmo=$JOB_TIMEOUT; [ "$left" -lt "$tmo" ] && tmo=$left
  local key dir
  key=$(printf '%s\n' "$APP" "$BACKEND" "$deck" "$@" | md5sum | cut -c1-10)
  dir="$RUN_ROOT/cases/$label.$key"
  [ -n "${FRESH:-}" ] && rm -rf "$dir"   # FRESH=1: a benchmark, run from step 0 whatever ran before
  mkdir -p "$dir" && ln -sfn "$dir" "$RUNS/$label"
  local t=$(date +%s.%N)
  local rc
  if grep -qs '^run.status: "completed"' "$dir"/*.summary.yaml; then
    echo "--- $label: completed in an earlier call on this machine ($dir): not run again"
    echo "(completed in an earlier call on this machine: $dir; not run again)" > "$WORK/$label.log"
    rc=0
  elif grep -qs '^run.status: "failed' "$dir"/*.summary.yaml; then
    # the same binary and job line fail the same way again: no device time on it (FRESH=1 to retry)
    echo "--- $label: failed in an earlier call on this machine ($dir): not run again"
    echo "(failed in an earlier call on this machine: $dir; not run again; FRESH=1 retries)" > "$WORK/$label.log"
    rc=1
  else
    local resume=()
    if compgen -G "$dir/*.checkpoint.h5" > /dev/null; then
      resume=(--resume)
      echo "--- $label: resuming from its checkpoint in $dir (cut in an earlier call on this machine)"
    fi
    echo "--- start $label ($(date +%T), limit ${tmo}s)"
    timeout -k 10 "$tmo" "$APP" run "$deck" --set execution.backend="$BACKEND" "${THREAD_ARGS[@]}" "$@" -o "$dir" "${resume[@]}" > "$WORK/$label.log" 2>&1
    rc=$?
  fi
  echo "$rc" > "$WORK/$label.rc"
  awk -v a="$t" -v b="$(date +%s.%N)" 'BEGIN{printf "%.1f\n", b-a}' > "$WORK/$label.wall"
  cp "$RUNS/$label"/*.summary.yaml "$WORK/$label.summary.yaml" 2>/dev/null
  cp "$RUNS/$label"/*.resolved.yaml "$WORK/$label.resolved.yaml" 2>/dev/null
  echo "--- end $label rc=$rc $(cat "$WORK/$label.wall") s"
}

declare -a LABELS PIDS
running=0
est=""
while read -r line; do
  # a comment's "est N s" is the estimate of the case on the next job line
  if [[ "$line" =~ ^[[:space:]]*# ]]; then
    [[ "$line" =~ est\ ([0-9]+)\ s ]] && est=${BASH_REMATCH[1]}
    continue
  fi
  line=${line%%#*}
  [ -z "${line// /}" ] && continue
  # split on blanks only: no globbing, so that `output.fields=[damage]` or a JSON list stays as written
  # even where a file of one letter exists in the working folder
  set -f
  # shellcheck disable=SC2206
  words=($line)
  set +f
  LABELS+=("${words[0]}")
  CASE_EST=$est run_case "${words[@]}" &
  PIDS+=($!)
  est=""
  running=$((running + 1))
  if [ "$running" -ge "$JOBS" ]; then wait -n; running=$((running - 1)); fi
done < "$JOBFILE"
# wait for the cases only (a bare `wait` would also wait for the samplers, which never end)
for p in "${PIDS[@]}"; do wait "$p" 2>/dev/null; done
if [ -n "$SMI" ]; then kill "$SMI" "$SMI2" 2>/dev/null; wait "$SMI" "$SMI2" 2>/dev/null; fi
BATCH_WALL=$((SECONDS - T0))

{
  echo "batch $NAME  JOBS=$JOBS  wall ${BATCH_WALL}s  $(nvidia-smi --query-gpu=name --format=csv,noheader 2>/dev/null | head -1)"
  printf '%-22s %5s %8s  %s\n' case rc wall_s "crack.type / tip / bonds / solve s"
  for l in "${LABELS[@]}"; do
    s="$WORK/$l.summary.yaml"
    info=""
    [ -f "$s" ] && info=$(grep -h -E '^(crack\.(type|class|wavelength|amplitude|tip_x|branches)|bonds\.broken|run\.status|time\.solve_seconds):' "$s" | sed 's/^crack\.//' | tr '\n' ' ')
    printf '%-22s %5s %8s  %s\n' "$l" "$(cat "$WORK/$l.rc" 2>/dev/null)" "$(cat "$WORK/$l.wall" 2>/dev/null)" "$info"
  done
  awk -F', ' 'NR>1 {gsub(/ %/,"",$2); u+=$2; n++} END {if (n) printf "GPU utilisation: mean %.0f %% over %d samples\n", u/n, n}' "$WORK/gpu_samples.csv" 2>/dev/null
} | tee "$WORK/table.txt"
tar czf "$RESULT_OUT/$NAME.tgz" -C "$WORK" . && echo "packed $NAME.tgz ($(du -h "$RESULT_OUT/$NAME.tgz" | cut -f1))"
( cd "$RUNS" && find -L . \( -name '*.h5' -o -name '*.h5.partial' \) ! -name '*.checkpoint.h5*' | tar czhf "$WORK/h5.tgz" -T - ) 2>/dev/null
if [ -f "$WORK/h5.tgz" ] && [ "$(stat -c %s "$WORK/h5.tgz")" -le 15700000 ]; then
  mv "$WORK/h5.tgz" "$RESULT_OUT/$NAME-h5.tgz" && echo "packed $NAME-h5.tgz ($(du -h "$RESULT_OUT/$NAME-h5.tgz" | cut -f1))"
else
  echo "result files not brought back: $(du -h "$WORK/h5.tgz" 2>/dev/null | cut -f1) > 15 MiB"
fi
# KEEP_CHECKPOINTS=1: the checkpoints of the cases that did not complete come back too
# (NAME-ckpt.tgz.part-aa, -ab, ...: a 405k-node checkpoint is 18 MB compressed), so that a case
# cut by its limit can be finished elsewhere, with other execution settings if need be
# (`peritherm run DECK --set ... -o DIR --resume` with the checkpoint in DIR, on the CPU when no device is left).
if [ -n "${KEEP_CHECKPOINTS:-}" ]; then
  ( cd "$RUNS" && for l in "${LABELS[@]}"; do
      grep -qs '^run.status: "completed"' "$l"/*.summary.yaml || compgen -G "$l/*.checkpoint.h5"
    done | tar czhf "$WORK/ckpt.tgz" -T - ) 2>/dev/null
  # in parts of at most 15.7 MB (8 files of 16 MiB come back from a call), 5 parts at most:
  #   cat NAME-ckpt.tgz.part-* | tar xz
  if [ -f "$WORK/ckpt.tgz" ] && [ "$(stat -c %s "$WORK/ckpt.tgz")" -le $((5 * 15700000)) ]; then
    split -b 15700000 "$WORK/ckpt.tgz" "$RESULT_OUT/$NAME-ckpt.tgz.part-" && rm -f "$WORK/ckpt.tgz" &&
      echo "packed $NAME-ckpt.tgz in $(ls "$RESULT_OUT/$NAME-ckpt.tgz.part-"* | wc -l) part(s) (cat $NAME-ckpt.tgz.part-* | tar xz)"
  elif [ -f "$WORK/ckpt.tgz" ]; then
    echo "checkpoints not brought back: $(du -h "$WORK/ckpt.tgz" | cut -f1) > 5 x 15.7 MB"
  fi
fi
exit 0
