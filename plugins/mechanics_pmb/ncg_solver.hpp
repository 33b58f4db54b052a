#pragma once
// The paper's nonlinear conjugate gradient solver (Algorithm 1): secant line
// search, Polak-Ribiere beta with reset, stopping rules Eq. 13a/13b with
// F_bmax = c s0 dV (Eq. 14). Works on any MechanicsModel; never touches bonds.
#include <string>

#include "ncg_steps.hpp"
#include "run/plugin.hpp"

namespace peritherm {
class Schema;
}

namespace peritherm::pmb {

Schema ncg_schema();

// The stopping scales of a model (Eqs. 13a, 13b, 14; ncg_steps.hpp), for
// every solver that stops "as ncg" (ncg on both backends, linear_pcg).
using ncg::StoppingScales;
inline double max_bond_force(const MechanicsModel& model) {  // Eq. 14
  return ncg::max_bond_force(model.spring_constant(), model.critical_stretch_ref(), model.node_volume());
}
inline double residual_tolerance2(const MechanicsModel& model, double ndof, double eps_cg) {  // Eq. 13b
  return ncg::residual_tolerance2(max_bond_force(model), ndof, eps_cg);
}
inline StoppingScales stopping_scales(const MechanicsModel& model, double ndof, double eps_cg, double eps_ls) {
  return ncg::stopping_scales(model.spring_constant(), model.grid_spacing(), model.critical_stretch_ref(),
                              model.node_volume(), ndof, eps_cg, eps_ls);
}

// The SolveReport of an ncg solve on either backend, with the warning an
// unconverged one logs ("WHO: step S: STATUS after ... iterations ...").
SolveReport ncg_report(const char* who, int status, long long iterations, double residual2, double tol2,
                       long force_evaluations, double seconds, int step, Log* log);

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
  struct Run;  // the vectors and scalars of one solve (ncg_solver.cpp)
  NcgOptions o_;
};

}  // namespace peritherm::pmb
