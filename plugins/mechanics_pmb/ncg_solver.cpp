#include "ncg_solver.hpp"

#include <chrono>
#include <cmath>
#include <sstream>
#include <vector>

#include "core/error.hpp"
#include "core/schema.hpp"
#include "ncg_steps.hpp"
#include "pmb_model.hpp"

namespace peritherm::pmb {

Schema ncg_schema() {
  Schema s("ncg",
           "nonlinear conjugate gradient of Algorithm 1: secant line search, Polak-Ribiere beta with "
           "reset, stopping rules Eq. 13a/13b, F_bmax = c s0 dV (Eq. 14)");
  s.add_real("eps_cg", 5e-5, Dimension::None, "NCG tolerance eps_CG of Eq. 13b (paper: 5e-5)").positive();
  s.add_real("eps_ls", 1e-5, Dimension::None, "line-search tolerance eps_LS of Eq. 13a (paper: 1e-5)").positive();
  s.add_int("max_iterations", 100000, "cap i_CG,max on NCG iterations per solve").range(1, std::nullopt);
  s.add_int("max_line_search", 20, "cap i_LS,max on secant iterations per line search").range(1, std::nullopt);
  s.add_int("n_reset", 50,
            "reset d = r after this many iterations (0 = never by count; beta <= 0 always resets). "
            "Not given in the paper")
      .range(0, std::nullopt);
  s.add_bool("reuse_first_eta", false,
             "use eta = r.d for the first secant step instead of re-evaluating F(u) (Algorithm 1 "
             "line 16): same iterates, 3 force evaluations per iteration instead of 4");
  s.add_choice("on_failure", "stop", {"stop", "continue"},
               "what the run does when a solve does not converge (cap, NaN/Inf, diverging line search)");
  return s;
}

NcgSolver::NcgSolver(const Params& p, const Setup&) {
  o_.eps_cg = p.real("eps_cg");
  o_.eps_ls = p.real("eps_ls");
  o_.max_iterations = p.integer("max_iterations");
  o_.max_line_search = p.integer("max_line_search");
  o_.n_reset = p.integer("n_reset");
  o_.reuse_first_eta = p.boolean("reuse_first_eta");
  o_.stop_on_failure = p.string("on_failure") == "stop";
}

SolveReport NcgSolver::solve(MechanicsModel& model, std::span<double> u, const RunState& state) {
  return solve(model, u, state.step.step, &state.log);
}

namespace {
using Clock = std::chrono::steady_clock;
void axpy(std::span<double> y, double a, std::span<const double> x) {  // y = y + a x
  const std::size_t n = y.size();
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < n; ++i) y[i] = ncg::axpy(y[i], a, x[i]);
}
bool all_finite(std::span<const double> v) {
  int bad = 0;
  const std::size_t n = v.size();
#pragma omp parallel for schedule(static) reduction(| : bad)
  for (std::size_t i = 0; i < n; ++i) bad |= std::isfinite(v[i]) ? 0 : 1;
  return !bad;
}
}  // namespace

SolveReport ncg_report(const char* who, int status, long long iterations, double residual2, double tol2,
                       long force_evaluations, double seconds, int step, Log* log) {
  SolveReport rep;
  rep.status = ncg::status_name(status);
  rep.converged = status == ncg::kConverged;
  rep.iterations = iterations;
  rep.residual2 = residual2;
  rep.tolerance2 = tol2;
  rep.force_evaluations = force_evaluations;
  rep.seconds = seconds;
  if (!rep.converged && log) {
    std::ostringstream os;
    os << who << ": step " << step << ": " << rep.status << " after " << rep.iterations << " iterations, "
       << rep.force_evaluations << " force evaluations, residual |F|^2 = " << rep.residual2 << " (tolerance " << tol2
       << ")";
    log->warn(os.str());
  }
  return rep;
}

// One solve of Algorithm 1: its vectors, its scalars (ncg_steps.hpp) and its
// steps. Every scalar decision is an ncg:: step shared with the CUDA solver.
struct NcgSolver::Run {
  const NcgOptions& o;
  MechanicsModel& model;
  std::span<double> u;
  int step;
  Log* log;
  std::size_t n;
  StoppingScales sc;
  std::vector<double> r, d, sv, F, ut;
  ncg::CgScalars cg;
  ncg::LineSearch ls;
  double blowup = 0;
  long ev0;
  Clock::time_point t0, last_report;

  Run(const NcgOptions& opt, MechanicsModel& m, std::span<double> u_, int step_, Log* log_)
      : o(opt), model(m), u(u_), step(step_), log(log_), n(m.dofs()),
        sc(stopping_scales(m, static_cast<double>(m.free_dofs()), opt.eps_cg, opt.eps_ls)),  // Eqs. 13a, 13b, 14
        r(n), d(n), sv(n), F(n), ut(n), ev0(m.force_evaluations()), t0(Clock::now()), last_report(t0) {}

  // Lines 4-9: r = F(u), d = s = r, delta_new = r.r.
  int start() {
    if (!all_finite(u)) {
      cg.dnew = NAN;
      return ncg::kNonFinite;
    }
    model.force(u, r);         // line 4
    d = r;                     // line 5
    sv = r;                    // line 6
    cg.dnew = det_dot(r, r);   // line 8
    const int status = ncg::start_status(cg.dnew, o.max_iterations, sc.tol2);
    if (status != ncg::kNonFinite) blowup = ncg::blowup_bound(o.divergence_factor, cg.dnew, sc.tol2);
    return status;
  }

  // Lines 10-21: the secant line search along d.
  int line_search() {
    const double dd = det_dot(d, d);          // line 11
    ncg::begin_line_search(ls, sc.sigma0);    // lines 10, 12
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < n; ++i) ut[i] = ncg::axpy(u[i], sc.sigma0, d[i]);  // line 13
    ls.eta_prev = model.force_dot(ut, d, F);  // line 14
    bool first = true;
    do {                                      // line 15
      // line 16; with reuse_first_eta the first eta is r.d (r = F(u) at this very u,
      // summed in force_dot's order)
      const double eta = (first && o.reuse_first_eta) ? model.dot_like_force(r, d) : model.force_dot(u, d, F);
      first = false;
      const int status = ncg::secant_step(ls, eta);  // lines 17, 19, 20
      if (status != ncg::kRunning) {
        ++cg.iterations;
        return status;
      }
      axpy(u, ls.alpha, d);                   // line 18
    } while (ncg::line_search_continues(ls, o.max_line_search, dd, sc.ls_tol2));  // line 21
    return ncg::kRunning;
  }

  // Lines 22-33: the new residual, Polak-Ribiere beta with reset, the new d.
  int end_iteration() {
    model.force(u, r);                        // line 22
    const double rr = det_dot(r, r);          // line 24
    const double rs = det_dot(r, sv);         // line 25
    sv = r;                                   // line 26
    const int status = ncg::end_iteration(cg, rr, rs, o.n_reset, blowup, o.max_iterations, sc.tol2);
    if (status == ncg::kNonFinite || status == ncg::kLineSearchDiverged) return status;
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < n; ++i) d[i] = ncg::direction(r[i], cg.beta, d[i], cg.reset);  // lines 30, 33
    return status;
  }

  // Progress inside a long solve (verbose log level: `peritherm run -v`): a
  // paper-scale step can take minutes on a CPU.
  void progress() {
    if (!log || log->level() < Log::Verbose || (cg.iterations & 63) != 0) return;
    const auto now = Clock::now();
    if (std::chrono::duration<double>(now - last_report).count() < 10.0) return;
    std::ostringstream os;
    os << "  step " << step << ": ncg iteration " << cg.iterations << ", |r|^2 " << cg.dnew << " (tolerance "
       << sc.tol2 << "), " << std::chrono::duration<double>(now - t0).count() << " s";
    log->debug(os.str());
    last_report = now;
  }

  SolveReport finish(int status) {
    return ncg_report("ncg", status, cg.iterations, cg.dnew, sc.tol2, model.force_evaluations() - ev0,
                      std::chrono::duration<double>(Clock::now() - t0).count(), step, log);
  }
};

SolveReport NcgSolver::solve(MechanicsModel& model, std::span<double> u, int step, Log* log) {
  PERITHERM_VERIFY(u.size() == model.dofs(), "ncg: u has the wrong size");
  Run run(o_, model, u, step, log);
  int status = run.start();                  // lines 4-9
  while (status == ncg::kRunning) {          // line 9
    run.progress();
    status = run.line_search();              // lines 10-21
    if (status != ncg::kRunning) break;
    status = run.end_iteration();            // lines 22-33
  }
  return run.finish(status);
}

}  // namespace peritherm::pmb
