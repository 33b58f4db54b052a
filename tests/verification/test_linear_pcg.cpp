// linear_pcg (plugins/solver_linear) against ncg (Algorithm 1) and an Eigen
// direct Newton solve on the small notched plate of test_pmb_ncg_direct
// (non-uniform T: a cold spot entering from the left, the right part fixed,
// a 45-degree notch); the linearisation K against the PMB force; reuse of
// the preconditioner.
#include <catch2/catch.hpp>
#include <cstdio>
#include <random>

#include "linear_pcg.hpp"
#include "ncg_solver.hpp"
#include "pmb_fixture.hpp"

using namespace pmbtest;
using peritherm::linear::LinearPcgOptions;
using peritherm::linear::LinearPcgSolver;
using peritherm::linear::LinearProblem;
using peritherm::linear::Operator;
using peritherm::linear::Precond;

static void setup(Plate& p, double amplitude = 100.0) {
  for (std::size_t n = 0; n < p.N(); ++n) {
    const double x = p.g.xn(n), y = p.g.yn(n);
    p.T[n] = p.T_ref - amplitude * std::exp(-std::pow((x - 1.0e-3) / 1.2e-3, 2)) * (1 + 0.3 * y / 1.5e-3);
    p.fixed[n] = x > 5e-3;
  }
  // notch shifted off the node lattice (see test_pmb_ncg_direct)
  cut_bonds_crossing(p.g, p.st, p.bonds, 0.0, 0.01e-3, 0.8e-3, 0.81e-3);
  p.prepare();
}

static LinearProblem problem(const Plate& p) { return LinearProblem{p.g, p.st, p.mat, p.bonds, p.T, p.fixed, p.T_ref}; }

static double maxabs(const std::vector<double>& v) {
  double m = 0;
  for (double x : v) m = std::max(m, std::abs(x));
  return m;
}
static double maxdiff(const std::vector<double>& a, const std::vector<double>& b) {
  double m = 0;
  for (std::size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(a[i] - b[i]));
  return m;
}

TEST_CASE("linear_pcg agrees with ncg and the direct solve", "[linear_pcg][verification]") {
  Plate p(6e-3, 3e-3, 0.5e-3, 4, 0.0, -1.5e-3);
  setup(p);
  const std::size_t N = p.N();
  std::vector<double> ud(2 * N, 0.0);
  p.model->thermal_expansion_guess(ud);
  REQUIRE(newton_direct(p, ud) > 0);
  const double uref = maxabs(ud);

  // ncg at a tight tolerance: the faithful reference of the same problem
  std::vector<double> un(2 * N);
  p.model->thermal_expansion_guess(un);
  pmb::NcgOptions no;
  no.eps_cg = 1e-10;
  no.eps_ls = 1e-9;
  pmb::NcgSolver ncg{no};
  auto rn = ncg.solve(*p.model, un);
  REQUIRE(rn.converged);

  struct Case {
    const char* name;
    Precond pc;
    Operator op;
  };
  const Case cases[] = {{"ic", Precond::IncompleteCholesky, Operator::Assembled},
                        {"block_jacobi", Precond::BlockJacobi, Operator::Assembled},
                        {"jacobi", Precond::Jacobi, Operator::Assembled},
                        {"none", Precond::None, Operator::Assembled},
                        {"block_jacobi matrix_free", Precond::BlockJacobi, Operator::MatrixFree}};
  for (const auto& cs : cases) {
    SECTION(std::string("tight tolerance, preconditioner ") + cs.name) {
      LinearPcgOptions o;
      o.eps_cg = 1e-10;
      o.preconditioner = cs.pc;
      o.op = cs.op;
      LinearPcgSolver s{o};
      std::vector<double> u(2 * N);
      p.model->thermal_expansion_guess(u);
      auto rep = s.solve(*p.model, u, problem(p));
      REQUIRE(rep.converged);
      CHECK(rep.residual2 <= rep.tolerance2);
      std::printf("linear_pcg %-26s eps 1e-10: %5ld PCG iterations, %ld corrections, %ld F evals; "
                  "max|u-u_ncg|/max|u| = %.2e, max|u-u_direct|/max|u| = %.2e\n",
                  cs.name, rep.iterations, s.stats().last_corrections, rep.force_evaluations,
                  maxdiff(u, un) / uref, maxdiff(u, ud) / uref);
      // Both solvers stop on Eq. 13b with the same nonlinear force at
      // eps = 1e-10; ncg's error there measured 1.5e-9 (test_pmb_ncg_direct);
      // allow 1e-6 as that test does.
      CHECK(maxdiff(u, un) / uref < 1e-6);
      CHECK(maxdiff(u, ud) / uref < 1e-6);
      // The solve needs a few modified-Newton corrections (nonlinearity ~ strain
      // ~ 1e-3 per step: 1e-3^k reaches 1e-10 x F_bmax in a handful).
      CHECK(s.stats().last_corrections <= 6);
    }
  }

  SECTION("paper tolerance: error comparable with ncg's") {
    std::vector<double> u(2 * N), u2(2 * N);
    p.model->thermal_expansion_guess(u);
    u2 = u;
    LinearPcgSolver s{LinearPcgOptions{}};
    auto rep = s.solve(*p.model, u, problem(p));
    REQUIRE(rep.converged);
    pmb::NcgSolver n2{pmb::NcgOptions{}};
    auto r2 = n2.solve(*p.model, u2);
    REQUIRE(r2.converged);
    const double el = maxdiff(u, ud) / uref, en = maxdiff(u2, ud) / uref;
    std::printf("eps 5e-5: linear_pcg %ld PCG it, %ld F evals, error %.2e | ncg %ld it, %ld F evals, error %.2e\n",
                rep.iterations, rep.force_evaluations, el, r2.iterations, r2.force_evaluations, en);
    // ncg's error at the paper tolerance measured 7.8e-4 with bound 1e-2 in
    // test_pmb_ncg_direct; the same residual bound allows linear_pcg the same.
    CHECK(el < 1e-2);
    CHECK(rep.force_evaluations < r2.force_evaluations);  // the point of the plugin
  }

  SECTION("polish false: the linearised solution, residual reported with the true force") {
    LinearPcgOptions o;
    o.polish = false;
    o.eps_cg = 1e-10;
    LinearPcgSolver s{o};
    std::vector<double> u(2 * N);
    p.model->thermal_expansion_guess(u);
    auto rep = s.solve(*p.model, u, problem(p));
    CHECK(rep.force_evaluations == 1);
    CHECK_FALSE(rep.converged);  // 1e-10 is beyond the linearisation error
    CHECK(rep.status == "linearisation_error");
    // K u = b to the linear tolerance
    std::vector<double> b(2 * N), Ku(2 * N);
    LinearPcgSolver::thermal_load(problem(p), p.model->spring_constant(), b);
    s.apply(u, Ku);
    double r2 = 0;
    for (std::size_t d = 0; d < 2 * N; ++d) r2 += (b[d] - Ku[d]) * (b[d] - Ku[d]);
    CHECK(r2 <= 0.25 * rep.tolerance2 * (1 + 1e-12));  // linear_rtol 0.5
    // Linearisation error of u: of the order of the strains (alpha dT ~ 1e-3):
    // measured below; bound 2e-2.
    const double e = maxdiff(u, ud) / uref;
    std::printf("polish false: max|u_lin-u_direct|/max|u| = %.2e, |F|^2/tol^2 = %.2e\n", e,
                rep.residual2 / rep.tolerance2);
    CHECK(e < 2e-2);
    CHECK(e > 1e-8);  // it is not the nonlinear solution
  }

  SECTION("non-finite input is reported") {
    std::vector<double> u(2 * N, 0.0);
    u[5] = NAN;
    LinearPcgSolver s{LinearPcgOptions{}};
    auto rep = s.solve(*p.model, u, problem(p));
    CHECK_FALSE(rep.converged);
    CHECK(rep.status == "non_finite");
  }
}

TEST_CASE("linear_pcg: K is the PMB linearisation", "[linear_pcg][verification]") {
  Plate p(6e-3, 3e-3, 0.5e-3, 4, 0.0, -1.5e-3);
  setup(p, 0.0);  // T = T_ref: the reference configuration is stress free, tangent at 0 is K
  const std::size_t N = p.N();
  LinearPcgSolver s{LinearPcgOptions{}};
  s.setup(problem(p));
  const auto& K = s.matrix();
  {  // symmetric (each bond entered from both ends with the same coefficient)
    Eigen::SparseMatrix<double> Kc = K, Kt = Kc.transpose();
    CHECK((Kc - Kt).norm() <= 1e-14 * Kc.norm());
  }
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(-1, 1);
  std::vector<double> d(2 * N), u(2 * N), F0(2 * N), F(2 * N), Kd(2 * N);
  for (std::size_t n = 0; n < N; ++n)
    if (!p.fixed[n]) d[n] = p.g.dx * U(rng), d[n + N] = p.g.dx * U(rng);
  s.apply(d, Kd);
  std::vector<double> zero(2 * N, 0.0);
  p.model->force(zero, F0);
  CHECK(maxabs(F0) == 0.0);  // stress free
  double err[2], lin = 0;
  const double eps[2] = {1e-3, 0.5e-3};  // strains ~ 1e-3: the size of the quench's
  for (int q = 0; q < 2; ++q) {
    for (std::size_t i = 0; i < 2 * N; ++i) u[i] = eps[q] * d[i];
    p.model->force(u, F);
    double e2 = 0, l2 = 0;
    for (std::size_t i = 0; i < 2 * N; ++i) {
      const double r = F[i] - F0[i] + eps[q] * Kd[i];
      e2 += r * r, l2 += eps[q] * eps[q] * Kd[i] * Kd[i];
    }
    err[q] = std::sqrt(e2);
    lin = std::sqrt(l2);
    std::printf("linearisation: eps %.1e: |F(eps d) - F(0) + K eps d| / |K eps d| = %.3e\n", eps[q], err[q] / lin);
  }
  // O(eps^2): halving eps quarters the error (3.6..4.4 leaves room for the
  // O(eps^3) term, relative size ~eps = 1e-3)
  CHECK(err[0] / err[1] == Approx(4.0).margin(0.4));
  CHECK(err[1] / lin < 1e-2);  // relative error ~ strain: measured ~1e-3
}

TEST_CASE("linear_pcg: the thermal load is F(0)", "[linear_pcg][verification]") {
  Plate p(6e-3, 3e-3, 0.5e-3, 4, 0.0, -1.5e-3);
  setup(p);
  const std::size_t N = p.N();
  std::vector<double> b(2 * N), F(2 * N), zero(2 * N, 0.0);
  LinearPcgSolver::thermal_load(problem(p), p.model->spring_constant(), b);
  p.model->force(zero, F);
  // same terms, summed in the same order; rounding of the two formulae (xi/|xi|
  // vs y/|y| with y = xi) differs by a few ulp: 1e-12 relative
  CHECK(maxdiff(b, F) <= 1e-12 * maxabs(F));
  CHECK(maxabs(F) > 0);
}

TEST_CASE("linear_pcg: preconditioner reuse gives identical results", "[linear_pcg]") {
  Plate p(6e-3, 3e-3, 0.5e-3, 4, 0.0, -1.5e-3);
  setup(p);
  const std::size_t N = p.N();
  for (Precond pc : {Precond::IncompleteCholesky, Precond::BlockJacobi}) {
    LinearPcgOptions o;
    o.preconditioner = pc;
    LinearPcgSolver reused{o};
    o.reuse = false;
    LinearPcgSolver fresh{o};
    std::vector<double> u1(2 * N), u2(2 * N);
    p.model->thermal_expansion_guess(u1);
    u2 = u1;
    // step 1
    auto a1 = reused.solve(*p.model, u1, problem(p));
    auto b1 = fresh.solve(*p.model, u2, problem(p));
    REQUIRE(a1.converged);
    CHECK(u1 == u2);
    // step 2: colder (only the thermal load changes), warm start
    for (auto& t : p.T) t -= 20.0;
    p.prepare();
    auto a2 = reused.solve(*p.model, u1, problem(p));
    auto b2 = fresh.solve(*p.model, u2, problem(p));
    REQUIRE(a2.converged);
    CHECK(reused.stats().reuses == 1);
    CHECK(reused.stats().setups == 1);
    CHECK(fresh.stats().setups == 2);
    CHECK(a2.iterations == b2.iterations);
    CHECK(u1 == u2);  // bit-identical
    // step 3: a bond breaks: the reusing solver must rebuild
    p.bonds.break_bond(p.g.index(20, 12), 0);
    auto a3 = reused.solve(*p.model, u1, problem(p));
    auto b3 = fresh.solve(*p.model, u2, problem(p));
    REQUIRE(a3.converged);
    CHECK(reused.stats().setups == 2);
    CHECK(u1 == u2);
    (void)b1, (void)b3;
    for (auto& t : p.T) t += 20.0;
    p.prepare();
  }
}

TEST_CASE("linear_pcg: isolated nodes and collinear bonds do not break the solve", "[linear_pcg]") {
  Plate p(6e-3, 3e-3, 0.5e-3, 4, 0.0, -1.5e-3);
  setup(p);
  const std::size_t N = p.N();
  // node A loses every bond; node B keeps only its horizontal bonds (no y stiffness)
  const std::size_t A = p.g.index(10, 6), B = p.g.index(24, 16);
  for (int k = 0; k < p.st.size(); ++k) {
    if (p.bonds.intact(A, k)) p.bonds.break_bond(A, k);
    if (p.bonds.intact(B, k) && p.st.offsets[k].dj != 0) p.bonds.break_bond(B, k);
  }
  p.prepare();
  for (Precond pc : {Precond::IncompleteCholesky, Precond::BlockJacobi, Precond::Jacobi}) {
    LinearPcgOptions o;
    o.preconditioner = pc;
    LinearPcgSolver s{o};
    std::vector<double> u(2 * N);
    p.model->thermal_expansion_guess(u);
    const double uA = u[A];
    auto rep = s.solve(*p.model, u, problem(p));
    CHECK(rep.converged);
    CHECK(u[A] == uA);  // no bonds: F = 0 for every u, left where it was
    for (double v : u) REQUIRE(std::isfinite(v));
  }
}
