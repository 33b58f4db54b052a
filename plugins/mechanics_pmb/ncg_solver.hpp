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
