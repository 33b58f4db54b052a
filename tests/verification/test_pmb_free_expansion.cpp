// Uniform temperature change on a free plate: the unrestricted thermal
// expansion u = alpha dT (x - x_a, y) stretches every bond by exactly
// alpha dT, so every bond force of Eq. 7 vanishes (boundary nodes included)
// and NCG (Algorithm 1) started from it stops before its first iteration.
#include <catch2/catch.hpp>

#include "ncg_solver.hpp"
#include "pmb_fixture.hpp"

using namespace pmbtest;

TEST_CASE("pmb free expansion: zero force everywhere and NCG stops at once", "[pmb][verification]") {
  for (int m : {3, 6}) {
    for (double dT : {-135.0, 80.0}) {
      Plate p(4e-3, 2e-3, 0.4e-3, m, 0.0, -1e-3);
      for (auto& t : p.T) t = p.T_ref + dT;
      p.prepare();
      std::vector<double> u(2 * p.N()), F(2 * p.N());
      p.model->thermal_expansion_guess(u);
      // the guess is the exact homogeneous expansion (anchored at the right end, y from 0)
      const double eps = p.mat.thermal_expansion * dT;
      double err_u = 0;
      for (std::size_t n = 0; n < p.N(); ++n) {
        err_u = std::max(err_u, std::abs(u[n] - eps * (p.g.xn(n) - p.g.x(p.g.nx - 1))));
        err_u = std::max(err_u, std::abs(u[n + p.N()] - eps * p.g.yn(n)));
      }
      // trapezoidal sums of a constant: exact up to round-off of ~60 additions
      CHECK(err_u < 1e-12 * std::abs(eps) * 4e-3);
      p.model->force(u, F);
      double fmax = 0;
      for (double f : F) fmax = std::max(fmax, std::abs(f));
      INFO("m = " << m << ", dT = " << dT << ": max|F| / F_bmax = " << fmax / p.Fbmax());
      // every bond has s - alpha dT = O(1e-16) (round-off of |xi + eta| / |xi|);
      // with ~100 bonds a node and s0 ~ 5e-4 that is < 1e-11 F_bmax.
      CHECK(fmax < 1e-10 * p.Fbmax());
      pmb::NcgSolver ncg{pmb::NcgOptions{}};
      auto rep = ncg.solve(*p.model, u);
      CHECK(rep.converged);
      CHECK(rep.status == "converged");
      CHECK(rep.iterations == 0);
      CHECK(rep.force_evaluations == 1);
    }
  }
}

TEST_CASE("pmb thermal-expansion guess follows T(x) from the fixed region", "[pmb][verification]") {
  // T varying along x only, right third fixed: u_x(x) = -int_x^{x_f} alpha dT,
  // u_y = alpha dT(x) y. Check against the trapezoidal integral of an affine
  // profile (exact for it).
  Plate p(6e-3, 2e-3, 0.4e-3, 3, 0.0, -1e-3);
  const double a = p.mat.thermal_expansion;
  for (std::size_t n = 0; n < p.N(); ++n) {
    const double x = p.g.xn(n);
    p.fixed[n] = x > 4e-3;
    p.T[n] = p.T_ref - 100.0 * std::max(0.0, (4e-3 - x) / 4e-3);
  }
  p.prepare();
  std::vector<double> u(2 * p.N());
  p.model->thermal_expansion_guess(u);
  int ifix = 0;
  while (p.g.x(ifix) <= 4e-3) ++ifix;  // first fixed column
  double err = 0;
  for (int j = 0; j < p.g.ny; ++j)
    for (int i = 0; i < ifix; ++i) {
      const std::size_t n = p.g.index(i, j);
      auto dT = [&](double x) { return -100.0 * std::max(0.0, (4e-3 - x) / 4e-3); };
      // exact integral of the piecewise-affine dT from x_i to x_ifix
      const double xa = p.g.x(i), xb = p.g.x(ifix);
      const double xm = std::min(4e-3, xb);
      const double I = 0.5 * (dT(xa) + dT(xm)) * (xm - xa);
      err = std::max(err, std::abs(u[n] + a * I));
      err = std::max(err, std::abs(u[n + p.N()] - a * dT(xa) * p.g.y(j)));
    }
  // a kink of dT at x = 4 mm sits between two nodes: the trapezoid there is off
  // by at most alpha * 100 K * dx / 8 ~ 2e-9 m; elsewhere exact.
  CHECK(err < a * 100.0 * p.g.dx / 8 + 1e-15);
  for (std::size_t n = 0; n < p.N(); ++n)
    if (p.fixed[n]) REQUIRE((u[n] == 0 && u[n + p.N()] == 0));
}

// prepare() rejects a non-finite temperature and names the first such node. From 1 MiB of T (131,072
// nodes) the check runs on the threads (finite_on_threads, then a serial search for the node): a plate of
// 525 x 270 nodes with +inf at node 50,000 and NaN at node 140,000 must name node 50000, one with NaN alone
// node 140000, and a finite field must pass. (Also on a small plate, whose check is serial.)
TEST_CASE("pmb prepare: a non-finite temperature is named at its first node, on the threads too", "[pmb]") {
  Plate big(70e-3, 36e-3, 0.4e-3, 3, 0.0, -18e-3, 2);
  REQUIRE(big.N() > 140000);
  REQUIRE(sizeof(double) * big.N() > (std::size_t(1) << 20));  // above the threads' threshold
  big.prepare();  // finite: no error
  big.T[50000] = HUGE_VAL;
  big.T[140000] = std::nan("");
  CHECK_THROWS_WITH(big.prepare(), Catch::Contains("not finite at node 50000"));
  big.T[50000] = big.T_ref;
  CHECK_THROWS_WITH(big.prepare(), Catch::Contains("not finite at node 140000"));
  big.T[140000] = big.T_ref;
  CHECK_NOTHROW(big.prepare());
  Plate small(4e-3, 2e-3, 0.4e-3, 3, 0.0, -1e-3);
  small.T[7] = -HUGE_VAL;
  CHECK_THROWS_WITH(small.prepare(), Catch::Contains("not finite at node 7"));
}
