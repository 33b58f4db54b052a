#!/usr/bin/env bash
# What a device call would carry (device README: the working tree's tracked and untracked-not-ignored
# files plus the carried paths, at most 64 MiB), counted as the device tool counts it: in disk blocks
# (du, KiB), which for this repository's ~1,300 small files is about 3 MiB more than their bytes.
# Session 22's call with a baseline in the carry was refused for size at 68.4 MiB this way while the
# byte count said 63.5 MiB. Exit 1 when over the limit.
#   tests/gpu/travel_size.sh [CARRIED_PATH ...]   # default: build-cuda-carry
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
cd "$ROOT"
[ $# -gt 0 ] || set -- build-cuda-carry
# one du over the whole list (--files0-from: xargs could split it into several du runs, each with its own total)
# (a tracked file deleted from the working tree, as for a call that leaves a large tgz out, does not travel:
# du skips it and says so, which must not end the script under pipefail)
tree_kib=$({ git ls-files -z; git ls-files -z --others --exclude-standard; } | { du -c -k --files0-from=- 2>/dev/null || true; } | tail -1 | cut -f1)
carry_kib=0
for p in "$@"; do [ -e "$p" ] && carry_kib=$(( carry_kib + $(du -s -k "$p" | cut -f1) )); done
total=$(( tree_kib + carry_kib ))
awk -v t="$tree_kib" -v c="$carry_kib" -v s="$total" \
  'BEGIN { printf "travel: working tree %d KiB + carry %d KiB = %d KiB (%.1f MiB; limit 64 MiB)\n", t, c, s, s / 1024 }'
if [ "$total" -gt 65536 ]; then
  echo "travel_size: over 64 MiB: leave out what the call does not need (e.g. build-cuda-carry/bin/bench_cuda, or large result tgz of data/device kept elsewhere for the call)" >&2
  exit 1
fi
