#pragma once
// The equations of the dynamic solvers (solver_dynamic: verlet, adr), once:
// host-device (PERITHERM_HD) inline functions on scalars, for the CPU loops
// and any device loop of the same solvers. F is the force density of the
// mechanics model (Eq. 12, N/m^3), so rho a = F is the equation of motion of
// the paper's Eq. 1 (b = 0).
//
// Velocity Verlet with viscous damping (a = F / rho - c_v v), the symmetric
// semi-implicit form (exact for c_v = 0):
//   v_{n+1/2} = v_n (1 - c_v dt / 2) + dt / 2 F_n / rho
//   u_{n+1}   = u_n + dt v_{n+1/2}
//   v_{n+1}   = (v_{n+1/2} + dt / 2 F_{n+1} / rho) / (1 + c_v dt / 2)
//
// Stable time step of a bond-based PD model (Silling and Askari 2005, Eq. 31
// with the bond stiffness of the model): dt < sqrt(2 rho / sum_j C_ij V_j),
// C_ij V_j the bond stiffness per unit volume, = A_k = c mu vf dV / |xi| of
// the linearised bond (the trace of the 2x2 bond stiffness of
// MechanicsModel::linear_bond_stiffness), summed over the node's bonds.
//
// Adaptive dynamic relaxation (Kilic and Madenci 2010, Eqs. 14-21), with
// dt = 1 and a fictitious diagonal mass lambda_ii >= 1/4 sum_j |K_ij|:
//   v^{1/2}   = F^0 / (2 lambda)
//   v^{n+1/2} = ((2 - c_n) v^{n-1/2} + 2 F^n / lambda) / (2 + c_n)
//   u^{n+1}   = u^n + v^{n+1/2}
//   c_n       = 2 sqrt(u^T K^n u / u^T u),
//   K^n_ii    = -(F^n_i - F^{n-1}_i) / (lambda_ii v^{n-1/2}_i)   (local diagonal stiffness)
#include "hd.hpp"

namespace peritherm::dynamic {

// Silling and Askari (2005): the critical time step for the bond stiffness
// sum (sum over the node's bonds of A_k, 1/s^2 * kg/m^3 = N/m^4).
PERITHERM_HD inline double critical_time_step(double rho, double bond_stiffness_sum) {
  return hd::sqrt(2.0 * rho / bond_stiffness_sum);
}

// Velocity Verlet, first and second half kick (inv_rho = 1 / rho, damping c_v in 1/s)
// and the drift. Written with the IEEE operations one by one (hd::*_rn: no
// contraction into fused multiply-adds on the device; on the host, whose build
// has no FMA contraction, the very operations of v * (1 - 0.5 c dt) + 0.5 dt F
// inv_rho etc. in C++'s left-to-right order), so that the device time loop
// gives the CPU loop's bits from the same forces.
PERITHERM_HD inline double verlet_first_half(double v, double F, double inv_rho, double dt, double damping) {
  // v * (1.0 - 0.5 * damping * dt) + 0.5 * dt * F * inv_rho
  const double keep = hd::sub_rn(1.0, hd::mul_rn(hd::mul_rn(0.5, damping), dt));
  return hd::add_rn(hd::mul_rn(v, keep), hd::mul_rn(hd::mul_rn(hd::mul_rn(0.5, dt), F), inv_rho));
}
PERITHERM_HD inline double verlet_second_half(double v_half, double F, double inv_rho, double dt, double damping) {
  // (v_half + 0.5 * dt * F * inv_rho) / (1.0 + 0.5 * damping * dt)
  const double kick = hd::add_rn(v_half, hd::mul_rn(hd::mul_rn(hd::mul_rn(0.5, dt), F), inv_rho));
  return hd::div_rn(kick, hd::add_rn(1.0, hd::mul_rn(hd::mul_rn(0.5, damping), dt)));
}
// u_{n+1} = u_n + dt v_{n+1/2}
PERITHERM_HD inline double verlet_drift(double u, double v_half, double dt) {
  return hd::add_rn(u, hd::mul_rn(dt, v_half));
}

// Kinetic energy of one dof per unit thickness (J/m): 1/2 rho v^2 dV.
PERITHERM_HD inline double kinetic_energy(double rho, double v, double dV) { return 0.5 * rho * v * v * dV; }

// ADR: the fictitious mass of a row from its Gershgorin sum sum_j |K_ij|
// (the stability bound of dt = 1 is lambda >= 1/4 sum_j |K_ij|; factor >= 1).
PERITHERM_HD inline double adr_mass(double row_abs_sum, double factor) { return 0.25 * factor * row_abs_sum; }
// ADR: the contribution of one dof to u^T K u (K_ii from the change of the
// acceleration a = F / lambda over the last step); 0 where v = 0.
PERITHERM_HD inline double adr_local_stiffness_term(double u, double a_new, double a_old, double v_half) {
  return v_half != 0.0 ? -u * u * (a_new - a_old) / v_half : 0.0;
}
// ADR: c_n = 2 sqrt(uKu / uu), 0 when the quotient is not positive, below 2
// (c_max) so that (2 - c) stays positive.
PERITHERM_HD inline double adr_damping(double uKu, double uu, double c_max) {
  if (!(uKu > 0.0) || !(uu > 0.0)) return 0.0;
  const double c = 2.0 * hd::sqrt(uKu / uu);
  return c < c_max ? c : c_max;
}
// ADR: the new half-step velocity, and the first one (v^{1/2} = F^0 / (2 lambda)).
PERITHERM_HD inline double adr_velocity(double v_half, double a, double c) {
  return ((2.0 - c) * v_half + 2.0 * a) / (2.0 + c);
}
PERITHERM_HD inline double adr_first_velocity(double a) { return 0.5 * a; }

}  // namespace peritherm::dynamic
