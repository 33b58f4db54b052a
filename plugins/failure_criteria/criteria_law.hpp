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
#include <optional>

#include "bond_law.hpp"
#include "core/hd.hpp"
#include "grid/weak_nodes.hpp"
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

// weak_nodes: the per-node test lives with Eq. 11's node_damage in the grid
// (framework/grid/weak_nodes.hpp), so that the kernel's diagnostics use it too.
using peritherm::weak_node;
using peritherm::weak_node_coefficients;
using peritherm::weak_node_threshold;

}  // namespace peritherm::failure::law
