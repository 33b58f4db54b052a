#pragma once
// The decisions of the built-in failure criteria, once (host-device,
// core/hd.hpp): the CPU criteria (critical_stretch.cpp, bridging_bonds.cpp)
// and their CUDA implementations (cuda/criteria_cuda.cu) call these, so both
// make the same decision on the same bits. Every operation is an IEEE one
// rounded on its own (hd::*_rn, bond::Ieee) or hd::exp / hd::hypot, which
// give the same bits on the host and the device.
//
//   Eqs. 6, 7, 9, 10, A2   a bond breaks when s - alpha_T (T_avg - T_ref) >= s0(T_avg)
//   Eq. 16a (per node)     D > d_min and a velocity longer than the floor (a direction)
//   Eq. 16b (per pair)     cos(v_i, v_j) < cos(theta_min), strict
//   weak_nodes (per node)  the node's intact bonds leave it (neighbours held) a
//                          stiffness below min_stiffness_ratio of an intact node's
#include <cstdint>
#include <optional>
#include <vector>

#include "bond_law.hpp"
#include "core/hd.hpp"
#include "grid/grid.hpp"
#include "run/material.hpp"

namespace peritherm::failure::law {

// Eqs. 9, 10 with G0 constant or G0(T_avg) of Eq. A2.
struct CriticalStretch {
  pmb::bond::Thermal th;
  double s0_const = 0;  // the fixed s0, or (G0(T)) a lower bound of s0 over all T
  bool variable = false;
  FractureEnergy fe;
  double modulus = 0, horizon = 0;  // k of Eq. 10, delta

  static CriticalStretch of(const Material& mat, double horizon, std::optional<double> s0_fixed, double T_ref) {
    CriticalStretch c;
    c.th = pmb::bond::Thermal::of(mat.thermal_expansion, T_ref);
    const FractureEnergy& fe = mat.fracture_energy;
    c.variable = !s0_fixed && fe.temperature_dependent;
    // A lower bound of s0 over all temperatures: G0(T) >= G0_min in Eq. A2
    // (G0_max >= G0_min is checked when the material is read), and Eq. 10 is
    // monotone in G0. Bonds below it are rejected without the exp() of Eq. A2.
    const double G0_low = fe.G0_min < fe.G0_max ? fe.G0_min : fe.G0_max;
    c.s0_const = s0_fixed ? *s0_fixed : mat.critical_stretch(c.variable ? G0_low : fe.G0, horizon);
    c.fe = fe;
    c.modulus = mat.eq10_modulus();
    c.horizon = horizon;
    return c;
  }
  // Bond with reference geometry o, eta = (ex, ey) = u_j - u_i, end temperatures Ti, Tj.
  PERITHERM_HD bool breaks(const pmb::bond::Geometry<double>& o, double ex, double ey, double Ti, double Tj) const {
    // Eqs. 6, 7, 9: the mechanical part of the stretch, by the pmb bond law.
    const double seff = pmb::bond::mechanical_stretch(o, ex, ey, Ti, Tj, th);
    if (!(seff >= s0_const)) return false;  // also rejects NaN
    if (!variable) return true;
    const double Tavg = hd::mul_rn(0.5, hd::add_rn(Ti, Tj));
    return seff >= eq10_critical_stretch(fe.at(Tavg), modulus, horizon);  // Eq. 10 with G0(T_avg), Eq. A2
  }
};

// Eq. 16. The velocity floor: at or below it a velocity has no direction.
PERITHERM_HD inline double bridging_floor(double min_velocity, double relative_min_velocity, double vmax) {
  const double r = hd::mul_rn(relative_min_velocity, vmax);
  return min_velocity > r ? min_velocity : r;
}
// |v| of a node: what the floor is compared with, and the largest of which sets it.
PERITHERM_HD inline double bridging_speed(double vx, double vy) { return hd::hypot(vx, vy); }
// Eq. 16a at one node: true when D > d_min and |v| is finite and above the
// floor; then (ex, ey) = v / |v| (else (0, 0): no NaN from 0/0). Normalising
// first keeps the cosine finite for any finite v (no underflow of |v_i| |v_j|).
PERITHERM_HD inline bool bridging_node(double vx, double vy, double D, double floor, double d_min, double& ex,
                                       double& ey) {
  const double a = bridging_speed(vx, vy);
  const bool has = hd::finite(a) && a > floor && D > d_min;
  ex = has ? hd::div_rn(vx, a) : 0.0;
  ey = has ? hd::div_rn(vy, a) : 0.0;
  return has;
}
// Eq. 16b for a pair with directions at both ends: the cosine below cos_min (strict).
PERITHERM_HD inline bool bridging_pair(double exi, double eyi, double exj, double eyj, double cos_min) {
  return hd::add_rn(hd::mul_rn(exi, exj), hd::mul_rn(eyi, eyj)) < cos_min;
}

// weak_nodes (not in the paper; docs/failure.md). The linearised bond-based
// force of node i with its neighbours held is K_i du_i with the 2 x 2 matrix
// K_i = sum over intact force-carrying bonds of c g(xi) vf / |xi| e e^T (Eq. 7's
// micromodulus g, the HHB volume factor vf, e = xi / |xi|; c and V cancel in the
// ratio). A node is weak when the smallest eigenvalue of K_i is below
// `threshold` = min_stiffness_ratio times that of an intact interior node: its
// bonds nearly all lie along one line, so it hangs on a near-mechanism that
// makes the solvers crawl (issue 21, session 10).
//
// Per offset k of [0, force_count): (xx, xy, yy) of g vf / |xi| e e^T, in three
// blocks of K (the host computes them once; the device gets the same numbers).
inline std::vector<double> weak_node_coefficients(const Stencil& s) {
  const int K = s.force_count;
  std::vector<double> c(3 * static_cast<std::size_t>(K));
  for (int k = 0; k < K; ++k) {
    const StencilOffset& o = s.offsets[k];
    const double w = o.micromodulus * o.volume_factor / o.length;
    const double ex = o.xi_x / o.length, ey = o.xi_y / o.length;
    c[k] = w * ex * ex, c[K + k] = w * ex * ey, c[2 * K + k] = w * ey * ey;
  }
  return c;
}
// min_stiffness_ratio times the smallest eigenvalue of the full stencil's K.
inline double weak_node_threshold(const std::vector<double>& c, int K, double min_stiffness_ratio) {
  double a = 0, b = 0, d = 0;
  for (int k = 0; k < K; ++k) a += c[k], b += c[K + k], d += c[2 * K + k];
  const double lmin = 0.5 * (a + d) - std::sqrt(0.25 * (a - d) * (a - d) + b * b);
  return min_stiffness_ratio * lmin;
}
// One node: `w` its bond words, the force-carrying offsets [0, K) visited in
// increasing k. True when it has an intact bond and lambda_min(K_i) < threshold,
// decided without a square root: lambda_min < t iff 2t > tr K_i, or
// (a - t)(d - t) - b^2 < 0 (t strictly between the two eigenvalues).
PERITHERM_HD inline bool weak_node(const std::uint32_t* w, int K, const double* c, double threshold) {
  double a = 0, b = 0, d = 0;
  bool any = false;
  for (int k = 0; k < K; ++k) {
    if (!((w[k >> 5] >> (k & 31)) & 1u)) continue;
    any = true;
    a = hd::add_rn(a, c[k]);
    b = hd::add_rn(b, c[K + k]);
    d = hd::add_rn(d, c[2 * K + k]);
  }
  if (!any) return false;  // nothing left to break
  if (hd::mul_rn(2.0, threshold) > hd::add_rn(a, d)) return true;
  return hd::sub_rn(hd::mul_rn(hd::sub_rn(a, threshold), hd::sub_rn(d, threshold)), hd::mul_rn(b, b)) < 0.0;
}

}  // namespace peritherm::failure::law
