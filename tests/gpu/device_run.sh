#!/usr/bin/env bash
# On the GPU machine (no package registry): parity test, benchmark and an
# optional full deck run, from binaries built elsewhere by
# tests/gpu/prepare_device_build.sh and carried as build-cuda-carry/ (or a
# full build-cuda/ with libs/). Run from the repository root:
#   bash tests/gpu/device_run.sh                      # parity + benchmark
#   bash tests/gpu/device_run.sh inputs/paper/fig5c.yaml   # + the deck on cuda
# Results go to $OUT (default ./device-out). Prints a short table last.
# Every step runs under `timeout` (STEP_TIMEOUT seconds, default 240; the deck
# DECK_TIMEOUT, default 420) with line-buffered stdout, so a stuck step ends
# with rc 124 and its log so far instead of eating the device budget.
# BENCH_NO_CPU=1 / BENCH_THREADS=T pass through to bench_cuda; SKIP_PARITY=1 /
# SKIP_BENCH=1 leave those steps out (a second call that only runs decks).
# TOTAL_BUDGET=S caps the decks so that the whole script ends within S seconds
# (a deck cut short stops at its next step with a checkpoint: SIGTERM).
set -uo pipefail
ROOT=$(pwd)
BUILD=${BUILD:-}
if [ -z "$BUILD" ]; then
  if [ -d build-cuda-carry ]; then BUILD=build-cuda-carry; else BUILD=build-cuda; fi
fi
# At most 8 files come back from the device machine's $OUT, so the logs,
# summaries and pictures are written to a work folder and packed into one
# device-results.tgz there at the end; each small enough HDF5 file comes back
# beside it (gzip-compressed).
RESULT_OUT=${OUT:-$ROOT/device-out}
OUT=${WORK_OUT:-/tmp/peritherm-device-work}
rm -rf "$OUT"; mkdir -p "$OUT" "$RESULT_OUT"
export LD_LIBRARY_PATH="$ROOT/$BUILD/libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
TEST="$BUILD/tests/test_cuda_parity"
BENCH="$BUILD/bin/bench_cuda"
APP="$BUILD/bin/peritherm"
declare -a T_NAME T_RC T_SEC
STEP_TIMEOUT=${STEP_TIMEOUT:-240}
DECK_TIMEOUT=${DECK_TIMEOUT:-420}
WRAP=()
command -v stdbuf >/dev/null 2>&1 && WRAP=(stdbuf -oL -eL)
step() {  # name, command...   (TMO: this step's time limit, default STEP_TIMEOUT)
  local name=$1; shift
  local tmo=${TMO:-$STEP_TIMEOUT}
  echo "=== $name (limit ${tmo}s): $*"
  local t0=$(date +%s.%N)
  if command -v timeout >/dev/null 2>&1; then
    timeout -k 10 "$tmo" ${WRAP[@]+"${WRAP[@]}"} "$@" 2>&1 | tee "$OUT/$name.log"
  else
    ${WRAP[@]+"${WRAP[@]}"} "$@" 2>&1 | tee "$OUT/$name.log"
  fi
  local rc=${PIPESTATUS[0]}
  T_NAME+=("$name"); T_RC+=("$rc"); T_SEC+=("$(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN{print b-a}')")
}
step gpu nvidia-smi -L
[ -z "${SKIP_PARITY:-}" ] && step parity "$TEST" -s --durations yes
[ -z "${SKIP_BENCH:-}" ] && step bench "$BENCH"
if command -v cuobjdump >/dev/null 2>&1; then
  # instruction mix of the force kernels (for the floor derivation in docs/performance.md)
  cuobjdump -sass "$BENCH" > "$OUT/bench_cuda.sass" 2>/dev/null && \
    for f in DADD DMUL DFMA MUFU.RSQ64H MUFU.RCP64H F2F.F32.F64 FFMA FADD FMUL MUFU.RSQ MUFU.RCP; do
      printf '%s %s\n' "$f" "$(grep -c "\b$f\b" "$OUT/bench_cuda.sass")"; done > "$OUT/sass_counts.txt"
fi
# Decks: DECK [ARGS...] [:: DECK [ARGS...]]... each run on cuda under its own
# label (deckname-cudaN), e.g.
#   device_run.sh inputs/paper/fig5c_tgap181.yaml :: inputs/paper/fig5c_tgap181.yaml --set execution.precision=fp32
declare -a LABELS
run_deck() {  # index deck args...
  local idx=$1 deck=$2; shift 2
  local name; name=$(basename "$deck" .yaml)
  local label="$name-cuda$idx"
  # The run writes where there is room (its HDF5 can exceed what comes back
  # from $OUT); the summary, resolved deck, log and pictures are copied back.
  local run_dir=${RUN_DIR:-/tmp/peritherm-run}/$label
  rm -rf "$run_dir"; mkdir -p "$run_dir"
  # TOTAL_BUDGET (seconds since the script started): a deck gets at most what
  # is left of it less 20 s (for plots and packing); none when under 30 s are left
  local tmo=$DECK_TIMEOUT
  if [ -n "${TOTAL_BUDGET:-}" ]; then
    local left=$((TOTAL_BUDGET - SECONDS - 20))
    if [ "$left" -lt 30 ]; then echo "=== deck$idx $label: skipped (TOTAL_BUDGET: ${left}s left)"; return; fi
    [ "$left" -lt "$tmo" ] && tmo=$left
  fi
  TMO=$tmo step "deck$idx" "$APP" run "$deck" --set execution.backend=cuda "$@" -o "$run_dir"
  # a deck cut short (time limit: SIGTERM, checkpoint) leaves NAME.h5.partial:
  # plot that and bring it back as well
  local res="$run_dir/$name.h5"
  [ ! -f "$res" ] && [ -f "$res.partial" ] && res="$res.partial"
  step "plot$idx" "$APP" plot "$res" -o "$run_dir"
  mkdir -p "$OUT/$label"
  cp "$run_dir"/*.summary.yaml "$run_dir"/*.resolved.yaml "$run_dir"/*.png "$OUT/$label/" 2>/dev/null
  # the HDF5 comes back only when small enough (16 MiB per file)
  local f=$res z="$RESULT_OUT/$label.$(basename "$res" | sed "s/^$name\.//").gz"
  [ -f "$f" ] && gzip -c "$f" > "$z" && [ "$(stat -c %s "$z")" -gt 15500000 ] && rm -f "$z"
  LABELS+=("$label")
}
idx=0
while [ $# -ge 1 ]; do
  args=()
  while [ $# -ge 1 ] && [ "$1" != "::" ]; do args+=("$1"); shift; done
  [ $# -ge 1 ] && shift   # the ::
  [ ${#args[@]} -ge 1 ] && { idx=$((idx + 1)); run_deck "$idx" "${args[@]}"; }
done
echo
echo "================ summary ($(nvidia-smi --query-gpu=name --format=csv,noheader 2>/dev/null | head -1))"
printf '%-8s %6s %10s\n' step rc seconds
for i in "${!T_NAME[@]}"; do printf '%-8s %6s %10.1f\n' "${T_NAME[$i]}" "${T_RC[$i]}" "${T_SEC[$i]}"; done
[ -f "$OUT/parity.log" ] && echo "--- parity" && grep -E "^(device|force|ncg|bonds|linear_pcg)|test cases|assertions|skipped" "$OUT/parity.log" | head -30
[ -f "$OUT/bench.log" ] && echo "--- bench" && sed -n '/^what /,$p' "$OUT/bench.log"
for label in ${LABELS[@]+"${LABELS[@]}"}; do
  echo "--- deck $label:"
  grep -h -E '^(crack|run|solver|bonds|time)\.' "$OUT/$label"/*summary*.yaml 2>/dev/null
done
tar czf "$RESULT_OUT/device-results.tgz" -C "$OUT" . && echo "packed: device-results.tgz ($(du -h "$RESULT_OUT/device-results.tgz" | cut -f1))"
ls "$RESULT_OUT"
exit 0
