#pragma once
// A large copy (and comparison) on the host's OpenMP threads (each thread one contiguous part; the same bytes as
// std::memcpy). One thread of a server host copies at about 10 GB/s, far below its memory's
// bandwidth: the step cycle's per-step copy u_prev = u took 1.1 ms a step at 405,000 nodes on the
// GPU machine's host (session 22: 1.82 s of a 31 s run). Below 1 MiB, or with one thread, or inside
// a parallel region, it is std::memcpy. The GPU backend's copies through its pinned staging buffer
// (pmb_cuda_impl.cuh PinnedStaging) use it for their host side.
#include <cstddef>

namespace peritherm {

void copy_on_threads(void* dst, const void* src, std::size_t bytes);
// std::memcmp(a, b, bytes) == 0 on the threads (the same parts as copy_on_threads): the crack
// analysis's per-step test whether the damage changed (CrackAnalysis::on_step).
bool equal_on_threads(const void* a, const void* b, std::size_t bytes);
// Every x[i] finite (|x| < inf: false for NaN and +-inf) on the threads, the same parts: the step
// cycle's checks of u after each solve (Simulation::do_step) and of T in pmb's prepare.
bool finite_on_threads(const double* x, std::size_t n);

}  // namespace peritherm
