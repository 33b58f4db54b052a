// NCG (Algorithm 1) against a direct sparse solve (Eigen SparseLU, Newton on
// the exact tangent) of the same small problem: non-uniform temperature
// (a cold spot entering from the left), the right part fixed, a notch.
#include <catch2/catch.hpp>
#include <cstdio>

#include "ncg_solver.hpp"
#include "pmb_fixture.hpp"

using namespace pmbtest;

static void setup(Plate& p) {
  for (std::size_t n = 0; n < p.N(); ++n) {
    const double x = p.g.xn(n), y = p.g.yn(n);
    p.T[n] = p.T_ref - 100.0 * std::exp(-std::pow((x - 1.0e-3) / 1.2e-3, 2)) * (1 + 0.3 * y / 1.5e-3);
    p.fixed[n] = x > 5e-3;
  }
  // 45 degree notch, shifted off the node lattice: a notch through nodes would
  // leave those nodes with only bonds along the notch (a transverse mechanism,
  // and non-unique solutions)
  cut_bonds_crossing(p.g, p.st, p.bonds, 0.0, 0.01e-3, 0.8e-3, 0.81e-3);
  p.prepare();
}

TEST_CASE("pmb NCG agrees with a sparse direct solve", "[pmb][verification]") {
  Plate p(6e-3, 3e-3, 0.5e-3, 4, 0.0, -1.5e-3);
  setup(p);
  const std::size_t N = p.N();
  std::vector<double> ud(2 * N, 0.0);
  p.model->thermal_expansion_guess(ud);
  const int steps = newton_direct(p, ud);
  REQUIRE(steps > 0);
  const double uref = maxabs(ud);
  {
    std::vector<double> F(2 * N);
    p.model->force(ud, F);
    double r2 = 0;
    for (double f : F) r2 += f * f;
    std::printf("direct: %d Newton steps, |F|^2 = %.3e (F_bmax^2 = %.3e)\n", steps, r2, p.Fbmax() * p.Fbmax());
  }

  SECTION("paper tolerances: error within what the residual tolerance allows") {
    std::vector<double> u(2 * N);
    p.model->thermal_expansion_guess(u);
    pmb::NcgSolver ncg{pmb::NcgOptions{}};
    auto rep = ncg.solve(*p.model, u);
    REQUIRE(rep.converged);
    CHECK(rep.residual2 <= rep.tolerance2);
    // The linearised error J^{-1} F(u) is the error implied by the residual
    // that Eq. 13b accepts; the true error must match it (the problem is
    // linear to ~1e-3 relative over that small distance): allow 5 %.
    auto e = linearised_error(p, u);
    std::vector<double> diff(2 * N);
    for (std::size_t d = 0; d < 2 * N; ++d) diff[d] = ud[d] - u[d];
    double num = 0, den = 0;
    for (std::size_t d = 0; d < 2 * N; ++d) num += (diff[d] - e[d]) * (diff[d] - e[d]), den += diff[d] * diff[d];
    std::printf("ncg (eps_cg 5e-5): %ld iterations, %ld F evals, max|u-u_direct|/max|u| = %.3e\n", rep.iterations,
                rep.force_evaluations, maxabs(diff) / uref);
    CHECK(std::sqrt(num / den) < 0.05);
    CHECK(maxabs(diff) / uref < 1e-2);  // measured 7.8e-4 at eps_cg = 5e-5
  }

  SECTION("tight tolerance: NCG converges to the direct solution") {
    std::vector<double> u(2 * N);
    p.model->thermal_expansion_guess(u);
    pmb::NcgOptions o;
    o.eps_cg = 1e-10;
    o.eps_ls = 1e-9;
    pmb::NcgSolver ncg{o};
    auto rep = ncg.solve(*p.model, u);
    REQUIRE(rep.converged);
    std::vector<double> diff(2 * N);
    for (std::size_t d = 0; d < 2 * N; ++d) diff[d] = ud[d] - u[d];
    std::printf("ncg (eps_cg 1e-10): %ld iterations, max|u-u_direct|/max|u| = %.3e\n", rep.iterations,
                maxabs(diff) / uref);
    CHECK(maxabs(diff) / uref < 1e-6);  // measured 1.5e-9 at eps_cg = 1e-10
  }

  SECTION("reuse_first_eta gives the same iterates with 3 evaluations per iteration") {
    std::vector<double> u1(2 * N), u2(2 * N);
    p.model->thermal_expansion_guess(u1);
    u2 = u1;
    pmb::NcgOptions o;
    o.max_line_search = 2;  // fixed count so the evaluation arithmetic is exact
    o.eps_ls = 1e-30;
    o.max_iterations = 40;
    pmb::NcgSolver a{o};
    o.reuse_first_eta = true;
    pmb::NcgSolver b{o};
    auto ra = a.solve(*p.model, u1);
    auto rb = b.solve(*p.model, u2);
    CHECK(ra.iterations == 40);
    CHECK(rb.iterations == 40);
    CHECK(ra.force_evaluations == 1 + 4 * 40);
    CHECK(rb.force_evaluations == 1 + 3 * 40);
    CHECK(ra.status == "max_iterations");
    CHECK(u1 == u2);  // bit-identical: r = F(u) at the same u, same reductions
  }

  SECTION("non-finite input is reported, not hidden") {
    std::vector<double> u(2 * N, 0.0);
    u[3] = NAN;
    pmb::NcgSolver ncg{pmb::NcgOptions{}};
    auto rep = ncg.solve(*p.model, u);
    CHECK_FALSE(rep.converged);
    CHECK(rep.status == "non_finite");
  }
}

TEST_CASE("pmb force is identical run to run and across thread counts", "[pmb]") {
  Plate p1(6e-3, 3e-3, 0.5e-3, 4, 0.0, -1.5e-3, 1);
  Plate p2(6e-3, 3e-3, 0.5e-3, 4, 0.0, -1.5e-3, 2);
  setup(p1);
  setup(p2);
  std::vector<double> u(2 * p1.N()), F1(2 * p1.N()), F2(2 * p1.N()), F3(2 * p1.N());
  p1.model->thermal_expansion_guess(u);
  for (std::size_t d = 0; d < u.size(); ++d) u[d] *= 1.0 + 0.1 * std::sin(double(d));
  const double d1 = p1.model->force_dot(u, u, F1);
  const double d2 = p2.model->force_dot(u, u, F2);
  const double d3 = p2.model->force_dot(u, u, F3);
  CHECK(F1 == F2);
  CHECK(F2 == F3);
  CHECK(d1 == d2);  // per-row partials summed in row order
  CHECK(d2 == d3);
  CHECK(p1.model->energy(u) == p2.model->energy(u));
}
