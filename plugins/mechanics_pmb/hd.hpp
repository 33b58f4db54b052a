#pragma once
// PERITHERM_HD marks a function for the host and the device: __host__
// __device__ under nvcc, nothing under a host compiler. Functions marked so
// (bond_law.hpp, ncg_steps.hpp) are the one definition the CPU code and the
// CUDA kernels both call. PERITHERM_PICK(device, host) chooses an expression
// by the side being compiled; hd::finite / sqrt / max / fma / fmaf pick the
// device or the host library function with it.
#include <cmath>

#ifdef __CUDACC__
#define PERITHERM_HD __host__ __device__
#else
#define PERITHERM_HD
#endif

#ifdef __CUDA_ARCH__
#define PERITHERM_PICK(device, host) device
#else
#define PERITHERM_PICK(device, host) host
#endif

namespace peritherm::hd {
PERITHERM_HD inline bool finite(double x) { return PERITHERM_PICK(isfinite(x), std::isfinite(x)); }
PERITHERM_HD inline double sqrt(double x) { return PERITHERM_PICK(::sqrt(x), std::sqrt(x)); }
PERITHERM_HD inline double max(double a, double b) { return PERITHERM_PICK(fmax(a, b), std::fmax(a, b)); }
PERITHERM_HD inline double fma(double a, double b, double c) { return PERITHERM_PICK(::fma(a, b, c), std::fma(a, b, c)); }
PERITHERM_HD inline float fmaf(float a, float b, float c) { return PERITHERM_PICK(::fmaf(a, b, c), std::fma(a, b, c)); }
}  // namespace peritherm::hd
