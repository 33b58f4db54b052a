#include "ncg_solver.hpp"

#include <chrono>
#include <cmath>
#include <sstream>
#include <vector>

#include "core/error.hpp"
#include "core/schema.hpp"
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
void axpy(std::span<double> y, double a, std::span<const double> x) {  // y += a x
  const std::size_t n = y.size();
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < n; ++i) y[i] += a * x[i];
}
bool all_finite(std::span<const double> v) {
  int bad = 0;
  const std::size_t n = v.size();
#pragma omp parallel for schedule(static) reduction(| : bad)
  for (std::size_t i = 0; i < n; ++i) bad |= std::isfinite(v[i]) ? 0 : 1;
  return !bad;
}
std::size_t count_free(MechanicsModel& model) {
  if (auto* p = dynamic_cast<PmbModel*>(&model)) return p->free_dofs();
  return model.dofs();
}
}  // namespace

SolveReport NcgSolver::solve(MechanicsModel& model, std::span<double> u, int step, Log* log) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::size_t n = model.dofs();
  PERITHERM_VERIFY(u.size() == n, "ncg: u has the wrong size");
  SolveReport rep;
  const long ev0 = model.force_evaluations();

  const StoppingScales sc =
      stopping_scales(model, static_cast<double>(count_free(model)), o_.eps_cg, o_.eps_ls);  // Eqs. 13a, 13b, 14
  const double tol2 = sc.tol2, ls_tol2 = sc.ls_tol2, sigma0 = sc.sigma0;
  rep.tolerance2 = tol2;

  std::vector<double> r(n), d(n), sv(n), F(n), ut(n);
  auto* pmb = dynamic_cast<PmbModel*>(&model);
  auto finish = [&](const std::string& status, double res2) {
    rep.status = status;
    rep.converged = status == "converged";
    rep.residual2 = res2;
    rep.force_evaluations = model.force_evaluations() - ev0;
    rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!rep.converged && log) {
      std::ostringstream os;
      os << "ncg: step " << step << ": " << status << " after " << rep.iterations << " iterations, "
         << rep.force_evaluations << " force evaluations, residual |F|^2 = " << res2
         << " (tolerance " << tol2 << ")";
      log->warn(os.str());
    }
    return rep;
  };

  if (!all_finite(u)) return finish("non_finite", NAN);
  model.force(u, r);                         // line 4
  d = r;                                     // line 5
  sv = r;                                    // line 6
  double dnew = det_dot(r, r);               // line 8
  if (!std::isfinite(dnew)) return finish("non_finite", dnew);
  const double r0 = std::sqrt(dnew);
  const double blowup = o_.divergence_factor * std::max(r0, std::sqrt(tol2));
  long i_reset = 0;
  // Progress inside a long solve (verbose log level: `peritherm run -v`): a
  // paper-scale step can take minutes on a CPU.
  auto last_report = std::chrono::steady_clock::now();
  const auto t_solve = last_report;

  while (rep.iterations < o_.max_iterations && dnew > tol2) {  // line 9
    if (log && log->level() >= Log::Verbose && (rep.iterations & 63) == 0) {
      const auto now = std::chrono::steady_clock::now();
      if (std::chrono::duration<double>(now - last_report).count() >= 10.0) {
        std::ostringstream os;
        os << "  step " << step << ": ncg iteration " << rep.iterations << ", |r|^2 " << dnew << " (tolerance "
           << tol2 << "), " << std::chrono::duration<double>(now - t_solve).count() << " s";
        log->debug(os.str());
        last_report = now;
      }
    }
    long i_ls = 0;                                             // line 10
    const double dd = det_dot(d, d);                           // line 11
    double alpha = -sigma0;                                    // line 12
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < n; ++i) ut[i] = u[i] + sigma0 * d[i];  // line 13
    double eta_prev = model.force_dot(ut, d, F);               // line 14
    bool first = true;
    do {                                                       // line 15
      double eta;
      if (first && o_.reuse_first_eta)
        // r = F(u) at this very u (line 22 or 4); summed in force_dot's order
        eta = pmb ? pmb->dot_like_force(r, d) : det_dot(r, d);
      else
        eta = model.force_dot(u, d, F);                        // line 16
      first = false;
      alpha = alpha * eta / (eta_prev - eta);                  // line 17
      if (!std::isfinite(alpha)) {
        ++rep.iterations;
        return finish(std::isfinite(eta) ? "line_search_diverged" : "non_finite", dnew);
      }
      axpy(u, alpha, d);                                       // line 18
      eta_prev = eta;                                          // line 19
      ++i_ls;                                                  // line 20
    } while (i_ls < o_.max_line_search && alpha * alpha * dd > ls_tol2);  // line 21
    model.force(u, r);                                         // line 22
    const double dold = dnew;                                  // line 23
    dnew = det_dot(r, r);                                      // line 24
    const double dmid = det_dot(r, sv);                        // line 25
    sv = r;                                                    // line 26
    const double beta = (dnew - dmid) / dold;                  // line 27
    ++rep.iterations;
    if (!std::isfinite(dnew)) return finish("non_finite", dnew);
    if (std::sqrt(dnew) > blowup) return finish("line_search_diverged", dnew);
    ++i_reset;                                                 // line 28
    if ((o_.n_reset > 0 && i_reset == o_.n_reset) || beta <= 0) {  // line 29
      d = r;                                                   // line 30
      i_reset = 0;                                             // line 31
    } else {
#pragma omp parallel for schedule(static)
      for (std::size_t i = 0; i < n; ++i) d[i] = r[i] + beta * d[i];  // line 33
    }
  }
  return finish(dnew <= tol2 ? "converged" : "max_iterations", dnew);
}

}  // namespace peritherm::pmb
