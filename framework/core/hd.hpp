#pragma once
// Host-device functions: the one definition the CPU code and the CUDA
// kernels both call (bond law, Algorithm 1 steps, failure criteria, Eq. 11,
// Eq. A2).
//
// PERITHERM_HD marks a function for the host and the device: __host__
// __device__ under nvcc, nothing under a host compiler. PERITHERM_PICK(device,
// host) chooses an expression by the side being compiled.
//
// hd::add_rn / sub_rn / mul_rn / div_rn / sqrt_rn are the IEEE operations,
// each rounded on its own (no contraction into fused multiply-adds: the
// __d*_rn intrinsics on the device, the plain operators on the host, whose
// build has no FMA contraction). Code written with them gives the same bits
// on both sides. hd::exp and hd::hypot are built from them (and from exact
// operations: floor, ldexp, frexp), so they too give the same bits on the
// host and the device -- which the host and the device libraries' exp and
// hypot do not promise (nor does glibc across CPUs: it picks an FMA variant
// where the CPU has one).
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

PERITHERM_HD inline double add_rn(double a, double b) { return PERITHERM_PICK(__dadd_rn(a, b), a + b); }
PERITHERM_HD inline double sub_rn(double a, double b) { return PERITHERM_PICK(__dsub_rn(a, b), a - b); }
PERITHERM_HD inline double mul_rn(double a, double b) { return PERITHERM_PICK(__dmul_rn(a, b), a * b); }
PERITHERM_HD inline double div_rn(double a, double b) { return PERITHERM_PICK(__ddiv_rn(a, b), a / b); }
PERITHERM_HD inline double sqrt_rn(double a) { return PERITHERM_PICK(__dsqrt_rn(a), std::sqrt(a)); }

PERITHERM_HD inline bool finite(double x) { return PERITHERM_PICK(isfinite(x), std::isfinite(x)); }
PERITHERM_HD inline double sqrt(double x) { return PERITHERM_PICK(::sqrt(x), std::sqrt(x)); }
PERITHERM_HD inline double max(double a, double b) { return PERITHERM_PICK(fmax(a, b), std::fmax(a, b)); }
PERITHERM_HD inline double fma(double a, double b, double c) { return PERITHERM_PICK(::fma(a, b, c), std::fma(a, b, c)); }
PERITHERM_HD inline float fmaf(float a, float b, float c) { return PERITHERM_PICK(::fmaf(a, b, c), std::fma(a, b, c)); }
// exact operations (no rounding, or IEEE-defined rounding of a subnormal result)
PERITHERM_HD inline double floor_exact(double x) { return PERITHERM_PICK(::floor(x), std::floor(x)); }
PERITHERM_HD inline double ldexp_exact(double x, int e) { return PERITHERM_PICK(::ldexp(x, e), std::ldexp(x, e)); }
PERITHERM_HD inline double frexp_exact(double x, int* e) { return PERITHERM_PICK(::frexp(x, e), std::frexp(x, e)); }
PERITHERM_HD inline double abs_exact(double x) { return PERITHERM_PICK(::fabs(x), std::fabs(x)); }

// e^x, within 1 ulp of the exact value (tests/unit/test_hd_math.cpp), the
// same bits on the host and the device. x = k ln2 + r with |r| <= ln2/2
// (Cody-Waite: ln2 in two parts, the high part with 21 trailing zero bits so
// that k ln2_hi is exact), e^r by its Taylor polynomial of degree 13 in Horner
// form (truncation r^14/14! < 5e-18), then 2^k exactly.
PERITHERM_HD inline double exp(double x) {
  if (x != x) return x;                        // NaN
  if (x > 709.782712893384) return HUGE_VAL;   // overflow (e^709.78 = DBL_MAX)
  if (x < -745.1332191019412) return 0.0;      // below half the least subnormal
  const double k = floor_exact(add_rn(mul_rn(x, 1.4426950408889634), 0.5));  // round(x / ln2)
  const double r = sub_rn(sub_rn(x, mul_rn(k, 6.93147180369123816490e-01)), mul_rn(k, 1.90821492927058770002e-10));
  // 1/j! for j = 13 .. 1, correctly rounded
  constexpr double c[13] = {1.6059043836821613e-10, 2.08767569878681e-09, 2.505210838544172e-08,
                            2.755731922398589e-07,  2.7557319223985893e-06, 2.48015873015873e-05,
                            0.0001984126984126984,  0.001388888888888889,   0.008333333333333333,
                            0.041666666666666664,   0.16666666666666666,    0.5,
                            1.0};
  double p = c[0];
  for (int j = 1; j < 13; ++j) p = add_rn(c[j], mul_rn(r, p));
  return ldexp_exact(add_rn(1.0, mul_rn(r, p)), static_cast<int>(k));
}

// sqrt(x^2 + y^2) without overflow or underflow, within 1 ulp of the exact
// value (in practice correctly rounded but for about 1 in 1000 arguments), the
// same bits on the host and the device: scaled by an exact power of two, then
// the square root corrected once (Borges 2019, "An improved algorithm for
// hypot(a, b)", the variant without FMA; glibc's own since 2.35).
PERITHERM_HD inline double hypot(double x, double y) {
  double ax = abs_exact(x), ay = abs_exact(y);
  if (ax != ax || ay != ay) return (ax == HUGE_VAL || ay == HUGE_VAL) ? HUGE_VAL : ax + ay;  // NaN, inf
  if (ax == HUGE_VAL || ay == HUGE_VAL) return HUGE_VAL;
  if (ax < ay) {
    const double t = ax;
    ax = ay, ay = t;
  }
  if (ax == 0.0) return 0.0;
  int e = 0;
  frexp_exact(ax, &e);
  ax = ldexp_exact(ax, -e), ay = ldexp_exact(ay, -e);  // ax in [0.5, 1)
  double h = sqrt_rn(add_rn(mul_rn(ax, ax), mul_rn(ay, ay)));
  double t1, t2;
  if (h <= mul_rn(2.0, ay)) {
    const double d = sub_rn(h, ay);
    t1 = mul_rn(ax, sub_rn(mul_rn(2.0, d), ax));
    t2 = mul_rn(sub_rn(d, mul_rn(2.0, sub_rn(ax, ay))), d);
  } else {
    const double d = sub_rn(h, ax);
    t1 = mul_rn(mul_rn(2.0, d), sub_rn(ax, mul_rn(2.0, ay)));
    t2 = add_rn(mul_rn(sub_rn(mul_rn(4.0, d), ay), ay), mul_rn(d, d));
  }
  h = sub_rn(h, div_rn(add_rn(t1, t2), mul_rn(2.0, h)));
  return ldexp_exact(h, e);
}

}  // namespace peritherm::hd
