// `adr`: adaptive dynamic relaxation (Kilic and Madenci 2010) to the
// quasi-static equilibrium F(u) = 0, stopping on Eq. 13b as ncg does.
#include <chrono>
#include <cmath>

#include "core/error.hpp"
#include "core/schema.hpp"
#include "dynamic_solvers.hpp"
#include "dynamics.hpp"
#include "ncg_solver.hpp"  // the stopping scales (Eqs. 13b, 14), the divergence guard and the report of ncg
#include "pmb_model.hpp"   // det_dot

namespace peritherm::dynamic {

namespace ncg = pmb::ncg;

Schema adr_schema() {
  Schema s("adr",
           "adaptive dynamic relaxation (Kilic and Madenci 2010) to the quasi-static equilibrium: "
           "fictitious diagonal mass lambda = mass_factor/4 sum_j |K_ij| from the linearised bond "
           "stiffness, damping c = 2 sqrt(u^T K u / u^T u) from the local diagonal stiffness, "
           "time step 1; stops on Eq. 13b with F_bmax of Eq. 14, as ncg");
  s.add_real("eps_cg", 5e-5, Dimension::None, "tolerance eps_CG of Eq. 13b (as ncg; paper: 5e-5)").positive();
  s.add_int("max_iterations", 200000, "cap on ADR iterations (force evaluations) per solve").range(1, std::nullopt);
  s.add_real("mass_factor", 1.0, Dimension::None,
             "fictitious mass lambda_ii = mass_factor * 1/4 sum_j |K_ij| (Gershgorin bound of the "
             "linearised stiffness); >= 1 for stability of the unit time step")
      .range(1.0, std::nullopt);
  s.add_real("c_max", 1.9, Dimension::None,
             "cap on the damping coefficient c_n (Kilic and Madenci: c < 2 keeps (2 - c) positive)")
      .range(0.0, 2.0, true, true);
  s.add_choice("on_failure", "stop", {"stop", "continue"},
               "what the run does when a solve does not converge (cap, NaN/Inf, divergence)");
  return s;
}

AdrSolver::AdrSolver(const Params& p, const Setup&) {
  o_.eps_cg = p.real("eps_cg");
  o_.max_iterations = p.integer("max_iterations");
  o_.mass_factor = p.real("mass_factor");
  o_.c_max = p.real("c_max");
  o_.stop_on_failure = p.string("on_failure") == "stop";
}

RowSums gershgorin_rows(const LinearBondStiffness& ks, const Stencil& st, const BondState* bonds, std::size_t N) {
  RowSums r;
  r.x.assign(N, 0.0);
  r.y.assign(N, 0.0);
  const int K = st.force_count;
  PERITHERM_VERIFY(ks.xx.size() == static_cast<std::size_t>(K), "adr: bond stiffness does not match the stencil");
#pragma omp parallel for schedule(static)
  for (std::size_t n = 0; n < N; ++n) {
    double sx = 0, sy = 0;
    for (int k = 0; k < K; ++k) {
      if (bonds && !bonds->intact(n, k)) continue;
      sx += std::abs(ks.xx[k]) + std::abs(ks.xy[k]);
      sy += std::abs(ks.xy[k]) + std::abs(ks.yy[k]);
    }
    r.x[n] = 2 * sx;  // the diagonal block's row and the neighbours' blocks
    r.y[n] = 2 * sy;
  }
  return r;
}

double full_stencil_stiffness(const LinearBondStiffness& ks) {
  double s = 0;
  for (std::size_t k = 0; k < ks.xx.size(); ++k) s += ks.xx[k] + ks.yy[k];
  return s;
}

SolveReport AdrSolver::solve(MechanicsModel& model, std::span<double> u, const RunState& state) {
  return solve(model, u, state.stencil, &state.bonds, state.fields.fixed, state.step.step, &state.log);
}

SolveReport AdrSolver::solve(MechanicsModel& model, std::span<double> u, const Stencil& st, const BondState* bonds,
                             std::span<const std::uint8_t> fixed, int step, Log* log) {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  const long ev0 = model.force_evaluations();
  const std::size_t n = model.dofs(), N = n / 2;
  PERITHERM_VERIFY(u.size() == n, "adr: u has the wrong size");
  const LinearBondStiffness* ks = model.linear_bond_stiffness();
  if (!ks) throw RunError("solver adr: the mechanics model has no linearised bond stiffness (the fictitious mass needs it)");
  // The fictitious mass, per dof; a node without a bond (isolated) gets the
  // full stencil's (it has no force: it does not move).
  const RowSums rows = gershgorin_rows(*ks, st, bonds, N);
  const double full = 2 * full_stencil_stiffness(*ks);
  std::vector<double> inv_mass(n, 0.0);
  for (std::size_t i = 0; i < N; ++i) {
    const bool is_fixed = !fixed.empty() && fixed[i];
    inv_mass[i] = is_fixed ? 0.0 : 1.0 / adr_mass(rows.x[i] > 0 ? rows.x[i] : full, o_.mass_factor);
    inv_mass[i + N] = is_fixed ? 0.0 : 1.0 / adr_mass(rows.y[i] > 0 ? rows.y[i] : full, o_.mass_factor);
  }
  const auto sc = pmb::stopping_scales(model, static_cast<double>(model.free_dofs()), o_.eps_cg, 1.0);  // Eqs. 13b, 14
  std::vector<double> F(n), a_old(n), v(n, 0.0);
  long it = 0;
  int status = ncg::kRunning;
  double rr = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (!std::isfinite(u[i])) status = ncg::kNonFinite;
  double blowup = 0;
  if (status == ncg::kRunning) {
    model.force(u, F);
    rr = pmb::det_dot(F, F);
    status = ncg::start_status(rr, o_.max_iterations, sc.tol2);
    blowup = ncg::blowup_bound(o_.divergence_factor, rr, sc.tol2);
  }
  if (status == ncg::kRunning) {
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < n; ++i) {
      a_old[i] = F[i] * inv_mass[i];
      v[i] = adr_first_velocity(a_old[i]);
      u[i] += v[i];
    }
  }
  while (status == ncg::kRunning) {
    model.force(u, F);
    ++it;
    double uKu = 0, uu = 0;
#pragma omp parallel for schedule(static) reduction(+ : uKu, uu)
    for (std::size_t i = 0; i < n; ++i) {
      if (inv_mass[i] == 0.0) continue;
      const double a = F[i] * inv_mass[i];
      uKu += adr_local_stiffness_term(u[i], a, a_old[i], v[i]);
      uu += u[i] * u[i];
      a_old[i] = a;
    }
    rr = pmb::det_dot(F, F);
    if (!std::isfinite(rr)) {
      status = ncg::kNonFinite;
      break;
    }
    if (std::sqrt(rr) > blowup) {
      status = ncg::kLineSearchDiverged;  // reported as ncg reports a diverging solve
      break;
    }
    status = ncg::loop_status(it, o_.max_iterations, rr, sc.tol2);
    if (status != ncg::kRunning) break;
    const double c = adr_damping(uKu, uu, o_.c_max);
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < n; ++i) {
      v[i] = adr_velocity(v[i], a_old[i], c);
      u[i] += v[i];
    }
  }
  ++solves_;
  iterations_ += it;
  return pmb::ncg_report("adr", status, it, rr, sc.tol2, model.force_evaluations() - ev0,
                         std::chrono::duration<double>(Clock::now() - t0).count(), step, log);
}

std::map<std::string, double> AdrSolver::statistics() const {
  return {{"adr_solves", double(solves_)}, {"adr_iterations", double(iterations_)}};
}

}  // namespace peritherm::dynamic
