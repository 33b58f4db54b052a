#!/usr/bin/env bash
# Builds the CUDA configuration here (build-cuda/) and collects what the GPU
# machine needs into build-cuda-carry/: bin/peritherm, bin/bench_cuda,
# tests/test_cuda_parity and every shared library they load (ldd), except
# glibc's own (libc, libm, ld-linux, libpthread, libdl, librt) and the driver
# (libcuda, which the GPU machine has). Carry build-cuda-carry and run
# tests/gpu/device_run.sh there (see that script).
#   tests/gpu/prepare_device_build.sh            # JOBS=2 by default
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
B="$ROOT/build-cuda"
C="$ROOT/build-cuda-carry"
NVCC=${NVCC:-/usr/local/cuda/bin/nvcc}
cmake -S "$ROOT" -B "$B" -DCMAKE_BUILD_TYPE=Release -DPERITHERM_ENABLE_CUDA=ON -DCMAKE_CUDA_ARCHITECTURES=90 \
  -DCMAKE_CUDA_COMPILER="$NVCC" >/dev/null
cmake --build "$B" -j"${JOBS:-2}" --target peritherm_app bench_cuda test_cuda_parity
rm -rf "$C"
mkdir -p "$C/bin" "$C/tests" "$C/libs"
cp "$B/bin/peritherm" "$B/bin/bench_cuda" "$C/bin/"
cp "$B/tests/test_cuda_parity" "$C/tests/"
for so in $(find "$B" -maxdepth 3 -name 'libperitherm.so*'); do cp -P "$so" "$C/libs/"; done
for bin in "$C/bin/peritherm" "$C/bin/bench_cuda" "$C/tests/test_cuda_parity" "$C"/libs/libperitherm.so; do
  ldd "$bin" | awk '/=>/ && $3 ~ /^\// {print $3}' ; done | sort -u | while read -r lib; do
  case "$(basename "$lib")" in
    libc.so*|libm.so*|ld-linux*|libpthread.so*|libdl.so*|librt.so*|libcuda.so*|libperitherm.so*) ;;
    *) cp -L "$lib" "$C/libs/" ;;
  esac
done
# cudart may be linked statically or opened by name: carry it if present
for lib in /usr/local/cuda/lib64/libcudart.so.[0-9]*; do [ -e "$lib" ] && cp -L "$lib" "$C/libs/" 2>/dev/null || true; done
strip --strip-unneeded "$C"/bin/* "$C"/tests/* 2>/dev/null || true
du -sh "$C"
size=$(du -sm "$C" | cut -f1)
if [ "$size" -ge 64 ]; then echo "build-cuda-carry is ${size} MiB: over the 64 MiB carry limit" >&2; exit 1; fi
echo "ready: carry build-cuda-carry; on the GPU machine: bash tests/gpu/device_run.sh [DECK]"
bash "$ROOT/tests/gpu/travel_size.sh" || echo "(the carry is ready, but a call with it would be refused for size)" >&2
