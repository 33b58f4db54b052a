#!/usr/bin/env bash
# Adds a baseline build to the carry: the CUDA peritherm of another commit,
# built in a temporary git worktree, with its own libperitherm.so, into
# build-cuda-carry/baseline/ (the other shared libraries are the carry's libs/).
# A device call then runs the same deck with both binaries on the same warm
# machine, so that a speed-up is measured against a baseline rerun in the same
# call (docs/performance.md). Run after tests/gpu/prepare_device_build.sh, which
# empties the carry.
#   tests/gpu/prepare_baseline.sh COMMIT [NAME]   # JOBS=2 by default; NAME: the folder under
#                                                 # build-cuda-carry (default baseline), so that
#                                                 # two baselines can travel together
# On the GPU machine:
#   LD_LIBRARY_PATH=$PWD/build-cuda-carry/baseline:$PWD/build-cuda-carry/libs \
#     build-cuda-carry/baseline/peritherm run DECK ...
# or BASELINE=NAME bash tests/gpu/device_batch.sh JOBFILE (BASELINE=1: NAME baseline).
set -euo pipefail
[ $# -ge 1 ] && [ $# -le 2 ] || { echo "usage: tests/gpu/prepare_baseline.sh COMMIT [NAME]" >&2; exit 2; }
NAME=${2:-baseline}
[[ "$NAME" =~ ^[A-Za-z0-9._-]+$ ]] && [ "$NAME" != bin ] && [ "$NAME" != libs ] && [ "$NAME" != tests ] ||
  { echo "prepare_baseline.sh: NAME must be a plain folder name other than bin, libs, tests" >&2; exit 2; }
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
C="$ROOT/build-cuda-carry"
[ -x "$C/bin/peritherm" ] || { echo "no $C/bin/peritherm: run tests/gpu/prepare_device_build.sh first" >&2; exit 1; }
COMMIT=$(git -C "$ROOT" rev-parse --short=12 "$1")
WT=${TMPDIR:-/tmp}/peritherm-baseline-$COMMIT
NVCC=${NVCC:-/usr/local/cuda/bin/nvcc}
[ -d "$WT" ] || git -C "$ROOT" worktree add --detach "$WT" "$COMMIT" >/dev/null
cmake -S "$WT" -B "$WT/build-cuda" -DCMAKE_BUILD_TYPE=Release -DPERITHERM_ENABLE_CUDA=ON \
  -DCMAKE_CUDA_ARCHITECTURES=90 -DCMAKE_CUDA_COMPILER="$NVCC" >/dev/null
cmake --build "$WT/build-cuda" -j"${JOBS:-2}" --target peritherm_app
B="$C/$NAME"
rm -rf "$B"
mkdir -p "$B"
cp "$WT/build-cuda/bin/peritherm" "$B/"
for so in $(find "$WT/build-cuda" -maxdepth 3 -name 'libperitherm.so*'); do cp -P "$so" "$B/"; done
strip --strip-unneeded "$B/peritherm" 2>/dev/null || true
echo "$COMMIT" > "$B/COMMIT"
# the baseline must not need a library that the carry lacks
missing=$(LD_LIBRARY_PATH="$B:$C/libs" ldd "$B/peritherm" | awk '/not found/ {print $1}' | grep -v '^libcuda' || true)
[ -z "$missing" ] || { echo "baseline needs libraries the carry lacks: $missing" >&2; exit 1; }
du -sh "$C"
size=$(du -sm "$C" | cut -f1)
if [ "$size" -ge 64 ]; then echo "build-cuda-carry is ${size} MiB: over the 64 MiB carry limit" >&2; exit 1; fi
echo "baseline $COMMIT in $B"
bash "$ROOT/tests/gpu/travel_size.sh" || echo "(the baseline is ready, but a call with this carry would be refused for size)" >&2
