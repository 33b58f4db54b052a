#pragma once
// The steps of the paper's Algorithm 1 (nonlinear CG with a secant line
// search), once: host-device (PERITHERM_HD) functions on the scalars of the
// algorithm, called by the CPU solver (ncg_solver.cpp) and by the device
// epilogues of the CUDA solver (cuda/ncg_cuda.cu, cuda/pmb_cuda.cu), and the
// stopping scales of Eqs. 13a, 13b, 14 (also used by linear_pcg on both
// backends). Line numbers are the paper's.
#include "bond_law.hpp"
#include "hd.hpp"

namespace peritherm::pmb::ncg {

// How a solve ends (the CUDA state stores the code; SolveReport the name).
enum Status : int { kRunning = 0, kConverged = 1, kMaxIterations = 2, kNonFinite = 3, kLineSearchDiverged = 4 };
inline const char* status_name(int s) {
  switch (s) {
    case kConverged: return "converged";
    case kMaxIterations: return "max_iterations";
    case kNonFinite: return "non_finite";
    case kLineSearchDiverged: return "line_search_diverged";
  }
  return "running";
}

// The scales of Algorithm 1's stopping rules, shared by every solver that
// stops "as ncg" (ncg, its CUDA version, linear_pcg), so the rules cannot drift:
//   F_bmax = c s0 dV                                  (Eq. 14)
//   tol2   = N_DOF eps_CG^2 F_bmax^2                   (Eq. 13b, on sum F_i^2)
//   ls_tol2 = eps_LS^2 s0^2 dx^2                       (Eq. 13a, on alpha^2 d.d)
//   sigma0 = 1 / (c dx)                                (Algorithm 1, line 7)
struct StoppingScales {
  double Fbmax, tol2, ls_tol2, sigma0;
};
PERITHERM_HD inline double max_bond_force(double c, double s0, double dV) { return c * s0 * dV; }  // Eq. 14
PERITHERM_HD inline double residual_tolerance2(double Fbmax, double ndof, double eps_cg) {        // Eq. 13b
  return ndof * eps_cg * eps_cg * Fbmax * Fbmax;
}
PERITHERM_HD inline StoppingScales stopping_scales(double c, double dx, double s0, double dV, double ndof,
                                                   double eps_cg, double eps_ls) {
  StoppingScales k;
  k.Fbmax = max_bond_force(c, s0, dV);
  k.tol2 = residual_tolerance2(k.Fbmax, ndof, eps_cg);
  k.ls_tol2 = eps_ls * eps_ls * s0 * s0 * dx * dx;
  k.sigma0 = 1.0 / (c * dx);
  return k;
}

// Line 9 with Eq. 13b: does the CG loop go on, and how it ended when not.
PERITHERM_HD inline bool cg_continues(long long iterations, long long max_iterations, double dnew, double tol2) {
  return iterations < max_iterations && dnew > tol2;
}
PERITHERM_HD inline int loop_status(long long iterations, long long max_iterations, double dnew, double tol2) {
  if (cg_continues(iterations, max_iterations, dnew, tol2)) return kRunning;
  return dnew <= tol2 ? kConverged : kMaxIterations;
}

// Lines 4-9 after r = F(u_0), delta_new = r.r: the status of the solve and
// the divergence guard |r| > factor max(|r_0|, sqrt(tol2)).
PERITHERM_HD inline int start_status(double rr, long long max_iterations, double tol2) {
  if (!hd::finite(rr)) return kNonFinite;
  return loop_status(0, max_iterations, rr, tol2);
}
PERITHERM_HD inline double blowup_bound(double factor, double rr0, double tol2) {
  return factor * hd::max(hd::sqrt(rr0), hd::sqrt(tol2));
}

// ---------------------------------------------------------------------------
// The secant line search (lines 10-21).
struct LineSearch {
  double alpha = 0;     // line 12: -sigma0
  double eta_prev = 0;  // line 14: F(u + sigma0 d).d
  long long i_ls = 0;   // line 10
};
PERITHERM_HD inline void begin_line_search(LineSearch& ls, double sigma0) {
  ls.i_ls = 0;         // line 10
  ls.alpha = -sigma0;  // line 12
}
// Lines 17, 19, 20 for eta = F(u).d: the new alpha (the caller moves u by
// alpha d, line 18). kRunning, or the status that ends the solve when alpha
// is not finite (then nothing changes).
PERITHERM_HD inline int secant_step(LineSearch& ls, double eta) {
  const double alpha = ls.alpha * eta / (ls.eta_prev - eta);  // line 17
  if (!hd::finite(alpha)) return hd::finite(eta) ? kLineSearchDiverged : kNonFinite;
  ls.alpha = alpha;
  ls.eta_prev = eta;  // line 19
  ++ls.i_ls;          // line 20
  return kRunning;
}
// Line 21 with Eq. 13a (dd = d.d of line 11).
PERITHERM_HD inline bool line_search_continues(const LineSearch& ls, long long max_line_search, double dd,
                                               double ls_tol2) {
  return ls.i_ls < max_line_search && ls.alpha * ls.alpha * dd > ls_tol2;
}

// ---------------------------------------------------------------------------
// The end of a CG iteration (lines 22-31) after r = F(u) with rr = r.r and
// rs = r.s (s the previous r).
struct CgScalars {
  double dnew = 0, dold = 0, dmid = 0, beta = 0;
  long long iterations = 0, i_reset = 0;
  int reset = 1;  // d = r next (line 30) rather than d = r + beta d (line 33)
};
PERITHERM_HD inline double polak_ribiere(double dnew, double dmid, double dold) { return (dnew - dmid) / dold; }
// Lines 28-31: restart with d = r every n_reset iterations (0: never by
// count) or when beta <= 0.
PERITHERM_HD inline bool restart(long long& i_reset, long long n_reset, double beta) {
  ++i_reset;                                                // line 28
  if ((n_reset > 0 && i_reset == n_reset) || beta <= 0) {  // line 29
    i_reset = 0;                                            // line 31
    return true;                                            // line 30
  }
  return false;  // line 33
}
// Lines 23-31 and the loop test of line 9; returns the status (kRunning to go on).
PERITHERM_HD inline int end_iteration(CgScalars& s, double rr, double rs, long long n_reset, double blowup,
                                      long long max_iterations, double tol2) {
  s.dold = s.dnew;                                 // line 23
  s.dnew = rr;                                     // line 24
  s.dmid = rs;                                     // line 25 (line 26: s = r, by the caller)
  s.beta = polak_ribiere(s.dnew, s.dmid, s.dold);  // line 27
  ++s.iterations;
  if (!hd::finite(rr)) return kNonFinite;
  if (hd::sqrt(rr) > blowup) return kLineSearchDiverged;
  s.reset = restart(s.i_reset, n_reset, s.beta) ? 1 : 0;
  return loop_status(s.iterations, max_iterations, rr, tol2);
}

// The vector updates, element by element, rounded alike on both backends:
// y + a x (lines 13 and 18), and the new direction (lines 30 / 33).
PERITHERM_HD inline double axpy(double y, double a, double x) { return bond::Ieee::add(y, bond::Ieee::mul(a, x)); }
PERITHERM_HD inline double direction(double r, double beta, double d, bool reset) {
  return reset ? r : axpy(r, beta, d);
}

}  // namespace peritherm::pmb::ncg
