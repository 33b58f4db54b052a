#pragma once
// The PMB bond law, once (paper Eqs. 4, 6, 7, 12 with the thermal strain):
//
//   y   = xi + eta                                   (Eq. 4; eta = u_j - u_i)
//   s   = |y| / |xi| - 1                             (Eq. 6)
//   e   = s - alpha_T (T_avg - T_ref)                (Eq. 7, the mechanical stretch;
//                                                     Eq. 9 compares it with s0)
//   f_i += c mu vf dV e / |y| * y                    (Eq. 12; coef = c mu vf dV)
//   w_i += 1/4 coef |xi| e^2                         (strain energy density, half a bond)
//   K_k  = coef / |xi| e_k e_k^T, e_k = xi / |xi|    (the bond force linearised about y = xi)
//
// Host-device (PERITHERM_HD) inline functions, templated on the arithmetic
// where the variants need it. Every user includes this header: the CPU force
// and energy (pmb_model.cpp), the CUDA force kernel (cuda/pmb_cuda.cu), the
// critical-stretch criterion (failure_criteria), the linearised stiffness
// and thermal load of linear_pcg (CPU and GPU). Plain C++ (no CUDA types):
// under a host compiler PERITHERM_HD is empty.
//
// Arithmetic policies (the rounding of each operation):
//   Ieee      every operation rounded on its own in the written order, no
//             contraction (__dadd_rn / __dmul_rn / __dsqrt_rn / __ddiv_rn on
//             the device, the plain operators on the host). The CPU kernel
//             and the CUDA `ieee` variant instantiate the same template with
//             it, so they do the same operations in the same order: bit-
//             identical bond forces.
//   Fast      the CUDA fp64 default: fused multiply-adds, 1/|y| from a
//             refined hardware reciprocal square root, the thermal term
//             carried per node as phi = 1/2 + alpha/2 (T - T_ref), so that
//             e = |y| / |xi| - (phi_i + phi_j).
//   Fp32      FP32 with the stretch formed without cancellation:
//             |y| - |xi| = q / (|y| + |xi|), q = eta.(2 xi + eta); the node
//             value theta = alpha (T - T_ref).
// Each policy says what a node carries for the thermal term (node_thermal,
// computed on the device from the uploaded T by prepare) and how the mechanical stretch is formed
// from it; the bond law below is the same code for all three.
#include <cmath>
#include <cstddef>

#include "hd.hpp"

namespace peritherm::pmb::bond {

// Reference geometry of one force-carrying offset (per stencil offset k).
template <class R>
struct Geometry {
  R xx, xy;     // xi (m)
  R inv_len;    // 1 / |xi|
  R len;        // |xi|
  R coef;       // c mu vf dV: Eq. 7's micromodulus times the HHB factor and Delta V_j of Eq. 12
};

// Eq. 7 / 8 factor of one offset: c mu vf dV (the CPU model, the CUDA model
// and linear_pcg take it from here).
PERITHERM_HD inline double coefficient(double c, double micromodulus, double volume_factor, double dV) {
  return c * micromodulus * volume_factor * dV;
}

// Thermal constants of a prepared model: alpha / 2 and alpha T_ref.
struct Thermal {
  double a2 = 0, aref = 0, alpha = 0, T_ref = 0;
  static Thermal of(double alpha, double T_ref) { return {0.5 * alpha, alpha * T_ref, alpha, T_ref}; }
};

// ---------------------------------------------------------------------------
struct Ieee {
  using real = double;
  using node = double;  // the node's temperature T (K)
  static PERITHERM_HD double add(double a, double b) { return hd::add_rn(a, b); }  // core/hd.hpp
  static PERITHERM_HD double sub(double a, double b) { return hd::sub_rn(a, b); }
  static PERITHERM_HD double mul(double a, double b) { return hd::mul_rn(a, b); }
  static PERITHERM_HD double div(double a, double b) { return hd::div_rn(a, b); }
  static PERITHERM_HD double sqrt(double a) { return hd::sqrt_rn(a); }
  static PERITHERM_HD node node_thermal(double T, const Thermal&) { return T; }
  // alpha_T (T_avg - T_ref) as 1/2 alpha (T_i + T_j) - alpha T_ref (Eq. 7)
  static PERITHERM_HD double thermal_strain(node Ti, node Tj, const Thermal& t) {
    return sub(mul(t.a2, add(Ti, Tj)), t.aref);
  }
  struct Norm {
    double L;  // |y|
  };
  static PERITHERM_HD Norm norm(double yx, double yy) { return {sqrt(add(mul(yx, yx), mul(yy, yy)))}; }
  static PERITHERM_HD double stretch(const Geometry<double>& o, double, double, double, double, const Norm& n) {
    return sub(mul(n.L, o.inv_len), 1.0);  // Eq. 6
  }
  static PERITHERM_HD double mechanical_stretch(const Geometry<double>& o, double ex, double ey, double yx,
                                                double yy, const Norm& n, node Ti, node Tj, const Thermal& t) {
    return sub(stretch(o, ex, ey, yx, yy, n), thermal_strain(Ti, Tj, t));  // Eq. 7
  }
  static PERITHERM_HD double over_length(double v, const Norm& n) { return div(v, n.L); }
  static PERITHERM_HD double madd(double a, double b, double acc) { return add(acc, mul(a, b)); }  // acc + a b
};

// The CUDA variants are host-device too (the host side, for tests and
// tools, does the same algebra with the host library).
// 1/sqrt(r2) from the hardware's approximate FP64 reciprocal square root
// (MUFU.RSQ64H, about 2^-22 relative), then one correction of third order:
// y (1 + e/2 + 3e^2/8) with e = 1 - r2 y^2 leaves ~1 ulp.
PERITHERM_HD inline double rsqrt_refined(double r2) {
#ifdef __CUDA_ARCH__
  double y;
  asm("rsqrt.approx.ftz.f64 %0, %1;" : "=d"(y) : "d"(r2));
  const double h = r2 * y;
  const double e = fma(-h, y, 1.0);
  const double p = fma(0.375, e, 0.5);
  return fma(y * e, p, y);
#else
  return 1.0 / std::sqrt(r2);
#endif
}

struct Fast {
  using real = double;
  using node = double;  // phi = 1/2 + alpha/2 (T - T_ref)
  // rounded operation by operation (no contraction on the device), so that a value computed on the
  // device is the host's bit for bit (the GPU computes it since session 18)
  static PERITHERM_HD double node_thermal(double T, const Thermal& t) {
    return hd::add_rn(0.5, hd::mul_rn(t.a2, hd::sub_rn(T, t.T_ref)));
  }
  struct Norm {
    double L, inv;  // |y|, 1/|y|
  };
  static PERITHERM_HD Norm norm(double yx, double yy) {
    const double r2 = hd::fma(yx, yx, yy * yy);
    const double ri = rsqrt_refined(r2);
    return {r2 * ri, ri};
  }
  static PERITHERM_HD double add(double a, double b) { return a + b; }
  static PERITHERM_HD double mul(double a, double b) { return a * b; }
  // s - alpha (T_avg - T_ref) = |y| / |xi| - (phi_i + phi_j)   (Eqs. 6, 7)
  static PERITHERM_HD double mechanical_stretch(const Geometry<double>& o, double, double, double, double,
                                                const Norm& n, node phi_i, node phi_j, const Thermal&) {
    return hd::fma(n.L, o.inv_len, -(phi_i + phi_j));
  }
  static PERITHERM_HD double over_length(double v, const Norm& n) { return v * n.inv; }
  static PERITHERM_HD double madd(double a, double b, double acc) { return hd::fma(a, b, acc); }
};

struct Fp32 {
  using real = float;
  using node = float;  // theta = alpha (T - T_ref)
  static PERITHERM_HD float node_thermal(double T, const Thermal& t) {
    return static_cast<float>(hd::mul_rn(t.alpha, hd::sub_rn(T, t.T_ref)));  // as Fast's: the host's bits
  }
  struct Norm {
    float L, inv;
  };
  static PERITHERM_HD Norm norm(float yx, float yy) {
    const float r2 = hd::fmaf(yx, yx, yy * yy);
    const float ri = PERITHERM_PICK(rsqrtf(r2), 1.0f / std::sqrt(r2));
    return {r2 * ri, ri};
  }
  static PERITHERM_HD float add(float a, float b) { return a + b; }
  static PERITHERM_HD float mul(float a, float b) { return a * b; }
  // |y| - |xi| = q / (|y| + |xi|), q = eta.(2 xi + eta); minus theta_avg (Eqs. 6, 7)
  static PERITHERM_HD float mechanical_stretch(const Geometry<float>& o, float hx, float hy, float yx, float yy,
                                               const Norm& n, node thi, node thj, const Thermal&) {
    const float q = hd::fmaf(hx, o.xx + yx, hy * (o.xy + yy));
    const float s = PERITHERM_PICK(__fdividef(q * o.inv_len, n.L + o.len), (q * o.inv_len) / (n.L + o.len));
    return s - 0.5f * (thi + thj);
  }
  static PERITHERM_HD float over_length(float v, const Norm& n) { return v * n.inv; }
  static PERITHERM_HD float madd(float a, float b, float acc) { return hd::fmaf(a, b, acc); }
};

// ---------------------------------------------------------------------------
// The bond law. eta = (ex, ey) = u_j - u_i (formed in FP64 by the caller and
// converted to the policy's real), Ti / Tj the nodes' thermal values of the
// policy. Adds the bond's force density to (fx, fy) (Eq. 12).
template <class A>
PERITHERM_HD inline void add_bond_force(const Geometry<typename A::real>& o, typename A::real ex,
                                        typename A::real ey, typename A::node Ti, typename A::node Tj,
                                        const Thermal& t, typename A::real& fx, typename A::real& fy) {
  const auto yx = A::add(o.xx, ex);  // xi + eta (Eq. 4)
  const auto yy = A::add(o.xy, ey);
  const auto n = A::norm(yx, yy);                                            // |xi + eta|
  const auto e = A::mechanical_stretch(o, ex, ey, yx, yy, n, Ti, Tj, t);     // Eqs. 6, 7
  const auto f = A::over_length(A::mul(o.coef, e), n);                       // g dV / |xi + eta|
  fx = A::madd(f, yx, fx);                                                   // Eq. 12
  fy = A::madd(f, yy, fy);
}

// Eq. 7: the mechanical stretch s - alpha (T_avg - T_ref) of a bond, rounded
// as the CPU kernel (and the CUDA ieee variant) forms it in the force.
PERITHERM_HD inline double mechanical_stretch(const Geometry<double>& o, double ex, double ey, double Ti, double Tj,
                                              const Thermal& t) {
  using A = Ieee;
  const double yx = A::add(o.xx, ex), yy = A::add(o.xy, ey);
  return A::mechanical_stretch(o, ex, ey, yx, yy, A::norm(yx, yy), Ti, Tj, t);
}

// Strain energy density of half a bond, 1/2 * (1/2 c mu |xi| e^2) vf dV (J/m^2 per dV).
PERITHERM_HD inline double half_bond_energy(const Geometry<double>& o, double e) { return 0.25 * o.coef * o.len * e * e; }

// The bond force linearised about the reference configuration (eta << xi):
// f ~ A (e.eta - |xi| alpha dT) e with A = coef / |xi|, e = xi / |xi|: the
// 2x2 stiffness A e e^T of one offset ...
struct Stiffness {
  double xx, xy, yy;
};
PERITHERM_HD inline Stiffness linear_stiffness(const Geometry<double>& o) {
  const double A = o.coef / o.len;
  const double ex = o.xx / o.len, ey = o.xy / o.len;
  return {A * ex * ex, A * ex * ey, A * ey * ey};
}
// ... and the thermal load of one bond at u = 0 (F(0) of the linearised
// force): -coef alpha dT / |xi| xi, added to (bx, by).
PERITHERM_HD inline void add_thermal_load(const Geometry<double>& o, double Ti, double Tj, const Thermal& t,
                                          double& bx, double& by) {
  const double th = Ieee::thermal_strain(Ti, Tj, t);
  const double f = -o.coef * th / o.len;
  bx += f * o.xx;
  by += f * o.xy;
}

}  // namespace peritherm::pmb::bond
