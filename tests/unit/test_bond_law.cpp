// The one bond law (bond_law.hpp) and the steps of Algorithm 1
// (ncg_steps.hpp) on the host: the Ieee policy does the operations of Eqs.
// 4, 6, 7, 12 in the written order (what the CPU kernel and the CUDA ieee
// variant both instantiate), the Fast and Fp32 policies agree with it to
// their rounding, and the Algorithm 1 steps take the documented decisions.
#include <catch2/catch.hpp>
#include <cmath>
#include <limits>

#include "bond_law.hpp"
#include "ncg_steps.hpp"

using namespace peritherm::pmb;

namespace {
bond::Geometry<double> geometry(double xx, double xy, double coef) {
  const double len = std::sqrt(xx * xx + xy * xy);
  return {xx, xy, 1.0 / len, len, coef};
}
}  // namespace

TEST_CASE("bond law: Ieee is Eqs. 4, 6, 7, 12 operation by operation", "[bond_law]") {
  const auto o = geometry(3e-4, -1e-4, 2.5e3);
  const auto th = bond::Thermal::of(8e-6, 414.15);
  const double ex = 1.3e-7, ey = -4.1e-8, Ti = 300.0, Tj = 301.5;
  double fx = 0.25, fy = -0.5;
  bond::add_bond_force<bond::Ieee>(o, ex, ey, Ti, Tj, th, fx, fy);
  // the CPU kernel's expression before issue 19, written out
  const double yx = o.xx + ex, yy = o.xy + ey;
  const double L = std::sqrt(yx * yx + yy * yy);
  const double s = L * o.inv_len - 1.0;
  const double e = s - (0.5 * 8e-6 * (Ti + Tj) - 8e-6 * 414.15);
  const double f = o.coef * e / L;
  CHECK(fx == 0.25 + f * yx);
  CHECK(fy == -0.5 + f * yy);
  CHECK(bond::mechanical_stretch(o, ex, ey, Ti, Tj, th) == e);
  CHECK(bond::half_bond_energy(o, e) == 0.25 * o.coef * o.len * e * e);
}

TEST_CASE("bond law: the Fast and Fp32 policies agree with Ieee to their rounding", "[bond_law]") {
  const auto o = geometry(2e-4, 1.5e-4, 1.7e3);
  const bond::Geometry<float> of{float(o.xx), float(o.xy), float(o.inv_len), float(o.len), float(o.coef)};
  const auto th = bond::Thermal::of(8e-6, 414.15);
  const double ex = -2.2e-7, ey = 3.0e-7, Ti = 290.0, Tj = 330.0;
  double ix = 0, iy = 0, fx = 0, fy = 0;
  float gx = 0, gy = 0;
  bond::add_bond_force<bond::Ieee>(o, ex, ey, Ti, Tj, th, ix, iy);
  bond::add_bond_force<bond::Fast>(o, ex, ey, bond::Fast::node_thermal(Ti, th), bond::Fast::node_thermal(Tj, th), th,
                                   fx, fy);
  bond::add_bond_force<bond::Fp32>(of, float(ex), float(ey), bond::Fp32::node_thermal(Ti, th),
                                   bond::Fp32::node_thermal(Tj, th), th, gx, gy);
  const double scale = o.coef * (std::abs(bond::mechanical_stretch(o, ex, ey, Ti, Tj, th)) + 1e-3);
  CHECK(std::abs(fx - ix) <= 1e-9 * scale);
  CHECK(std::abs(fy - iy) <= 1e-9 * scale);
  CHECK(std::abs(gx - ix) <= 1e-3 * scale);
  CHECK(std::abs(gy - iy) <= 1e-3 * scale);
}

TEST_CASE("bond law: the linearised stiffness and thermal load", "[bond_law]") {
  const auto o = geometry(3e-4, 4e-4, 10.0);  // |xi| = 5e-4
  const bond::Stiffness k = bond::linear_stiffness(o);
  const double A = 10.0 / 5e-4;
  CHECK(k.xx == Approx(A * 0.36));
  CHECK(k.xy == Approx(A * 0.48));
  CHECK(k.yy == Approx(A * 0.64));
  // F(0) of the linearised force equals the nonlinear force at eta = 0 (s = 0 there)
  const auto th = bond::Thermal::of(8e-6, 400.0);
  double bx = 0, by = 0, fx = 0, fy = 0;
  bond::add_thermal_load(o, 350.0, 360.0, th, bx, by);
  bond::add_bond_force<bond::Ieee>(o, 0.0, 0.0, 350.0, 360.0, th, fx, fy);
  CHECK(bx == Approx(fx).epsilon(1e-9));
  CHECK(by == Approx(fy).epsilon(1e-9));
}

TEST_CASE("Algorithm 1 steps: secant step, line-search test, Polak-Ribiere reset", "[ncg][steps]") {
  ncg::LineSearch ls;
  ncg::begin_line_search(ls, 0.5);
  CHECK(ls.alpha == -0.5);
  CHECK(ls.i_ls == 0);
  ls.eta_prev = 3.0;
  REQUIRE(ncg::secant_step(ls, 1.0) == ncg::kRunning);  // alpha = -0.5 * 1 / (3 - 1)
  CHECK(ls.alpha == -0.25);
  CHECK(ls.eta_prev == 1.0);
  CHECK(ls.i_ls == 1);
  CHECK(ncg::line_search_continues(ls, 20, 1.0, 0.01));
  CHECK_FALSE(ncg::line_search_continues(ls, 1, 1.0, 0.01));   // i_LS cap
  CHECK_FALSE(ncg::line_search_continues(ls, 20, 1.0, 0.1));   // Eq. 13a met
  // eta_prev == eta: alpha not finite; diverged when eta is finite, non-finite otherwise
  ncg::LineSearch flat = ls;
  CHECK(ncg::secant_step(flat, 1.0) == ncg::kLineSearchDiverged);
  CHECK(flat.alpha == ls.alpha);  // nothing changed
  CHECK(ncg::secant_step(flat, std::numeric_limits<double>::quiet_NaN()) == ncg::kNonFinite);

  long long i_reset = 0;
  CHECK_FALSE(ncg::restart(i_reset, 3, 0.5));
  CHECK_FALSE(ncg::restart(i_reset, 3, 0.5));
  CHECK(ncg::restart(i_reset, 3, 0.5));  // every n_reset iterations
  CHECK(i_reset == 0);
  CHECK(ncg::restart(i_reset, 0, -1e-3));  // beta <= 0 always resets
  CHECK_FALSE(ncg::restart(i_reset, 0, 1.0));  // n_reset 0: never by count

  ncg::CgScalars cg;
  cg.dnew = 4.0;
  CHECK(ncg::end_iteration(cg, 1.0, 0.5, 50, 1e6, 100, 1e-3) == ncg::kRunning);
  CHECK(cg.dold == 4.0);
  CHECK(cg.beta == (1.0 - 0.5) / 4.0);
  CHECK(cg.iterations == 1);
  CHECK(ncg::end_iteration(cg, 1e-4, 0.0, 50, 1e6, 100, 1e-3) == ncg::kConverged);
  CHECK(ncg::end_iteration(cg, 1e14, 0.0, 50, 1e6, 100, 1e-3) == ncg::kLineSearchDiverged);
  CHECK(ncg::loop_status(100, 100, 1.0, 1e-3) == ncg::kMaxIterations);
  CHECK(ncg::start_status(std::numeric_limits<double>::infinity(), 100, 1e-3) == ncg::kNonFinite);
  CHECK(ncg::blowup_bound(10.0, 4.0, 1.0) == 20.0);

  const auto sc = ncg::stopping_scales(2.0, 0.1, 1e-3, 0.01, 8.0, 5e-5, 1e-5);
  CHECK(sc.Fbmax == 2.0 * 1e-3 * 0.01);                                        // Eq. 14
  CHECK(sc.tol2 == 8.0 * 5e-5 * 5e-5 * sc.Fbmax * sc.Fbmax);                   // Eq. 13b
  CHECK(sc.ls_tol2 == 1e-5 * 1e-5 * 1e-3 * 1e-3 * 0.1 * 0.1);                   // Eq. 13a
  CHECK(sc.sigma0 == 1.0 / (2.0 * 0.1));                                       // line 7
}
