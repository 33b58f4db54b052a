#pragma once
// The paper's nonlinear conjugate gradient solver (Algorithm 1): secant line
// search, Polak-Ribiere beta with reset, stopping rules Eq. 13a/13b with
// F_bmax = c s0 dV (Eq. 14). Works on any MechanicsModel; never touches bonds.
#include <string>

#include "run/plugin.hpp"

namespace peritherm {
class Schema;
}

namespace peritherm::pmb {

Schema ncg_schema();

// The scales of Algorithm 1's stopping rules, shared by every solver that
// stops "as ncg" (ncg, its CUDA version, linear_pcg), so the rules cannot drift:
//   F_bmax = c s0 dV                                  (Eq. 14)
//   tol2   = N_DOF eps_CG^2 F_bmax^2                   (Eq. 13b, on sum F_i^2)
//   ls_tol2 = eps_LS^2 s0^2 dx^2                       (Eq. 13a, on alpha^2 d.d)
//   sigma0 = 1 / (c dx)                                (Algorithm 1, line 7)
struct StoppingScales {
  double Fbmax, tol2, ls_tol2, sigma0;
};
inline double max_bond_force(const MechanicsModel& model) {  // Eq. 14
  return model.spring_constant() * model.critical_stretch_ref() * model.node_volume();
}
inline double residual_tolerance2(const MechanicsModel& model, double ndof, double eps_cg) {  // Eq. 13b
  const double Fbmax = max_bond_force(model);
  return ndof * eps_cg * eps_cg * Fbmax * Fbmax;
}
inline StoppingScales stopping_scales(const MechanicsModel& model, double ndof, double eps_cg, double eps_ls) {
  const double c = model.spring_constant(), dx = model.grid_spacing(), s0 = model.critical_stretch_ref();
  StoppingScales k;
  k.Fbmax = max_bond_force(model);
  k.tol2 = residual_tolerance2(model, ndof, eps_cg);
  k.ls_tol2 = eps_ls * eps_ls * s0 * s0 * dx * dx;
  k.sigma0 = 1.0 / (c * dx);
  return k;
}

struct NcgOptions {
  double eps_cg = 5e-5;        // Eq. 13b
  double eps_ls = 1e-5;        // Eq. 13a
  long max_iterations = 100000;  // i_CG,max
  long max_line_search = 20;     // i_LS,max
  long n_reset = 50;             // 0 = never reset by count (beta <= 0 still resets)
  bool reuse_first_eta = false;  // eta of the first secant step = r.d (3 F per iteration, same iterates)
  bool stop_on_failure = true;
  double divergence_factor = 1e6;  // |r| > factor * |r_0|: line_search_diverged
};

class NcgSolver final : public Solver {
 public:
  NcgSolver(const Params& p, const Setup& s);
  explicit NcgSolver(NcgOptions o) : o_(o) {}
  SolveReport solve(MechanicsModel& model, std::span<double> u, const RunState& state) override;
  // The same without a RunState (tests, benchmarks); log may be null.
  SolveReport solve(MechanicsModel& model, std::span<double> u, int step = 0, Log* log = nullptr);
  bool stop_on_failure() const override { return o_.stop_on_failure; }
  const NcgOptions& options() const { return o_; }

 private:
  NcgOptions o_;
};

}  // namespace peritherm::pmb
