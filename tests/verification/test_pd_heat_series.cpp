// pd_heat verification (a): 1D transient conduction in a strip with
// prescribed end temperatures and a uniform initial temperature, against the
// exact Fourier series. Plus the 2D calibration of the micro-conductivity.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <vector>

#include "pd_heat_fixture.hpp"

using namespace pd_heat_test;

namespace {
// Strip 0 < x < h, T(0) = Tb, T(h) = To, T(x, 0) = To:
// T = Tb + (To - Tb) [x/h + sum_n 2/(n pi) sin(n pi x/h) exp(-D n^2 pi^2 t / h^2)]
double series(double x, double t, double h, double D, double Tb, double To) {
  double s = x / h;
  for (int n = 1; n <= 4000; ++n) {
    const double e = std::exp(-D * n * n * M_PI * M_PI * t / (h * h));
    if (e < 1e-18) break;
    s += 2.0 / (n * M_PI) * std::sin(n * M_PI * x / h) * e;
  }
  return Tb + (To - Tb) * s;
}

// Max |T_pd - T_exact| over the centre row of the strip at time t.
struct StripResult {
  double err_centre = 0, err_all = 0;
};
StripResult run_strip(double delta, int m, double t_end, const std::string& extra = "") {
  const double h = 2e-3, w = 1e-3;
  const double dx = delta / m;
  const int layer = m + 1;  // prescribed layer >= the stencil reach on both ends
  const double x0 = -layer * dx;
  HeatCase c(h + 2 * layer * dx, w, x0, delta, m,
             "{bath: prescribed, gap_mode: adiabatic, oven: prescribed, gap: " + std::to_string(h) +
                 ", T_bath: 300, T_oven: 400, rtol: 1.0e-6, atol: 1.0e-4" + extra + "}");
  const double D = c.diffusivity();
  std::vector<double> T(c.grid.size());
  StepInfo st;
  st.front = 0.0;  // stationary regions: bath x < 0, strip 0 <= x < h, oven x >= h
  st.step = 0, st.time = 0;
  c.heat->evaluate(st, T);
  st.step = 1, st.time = t_end;
  c.heat->evaluate(st, T);
  StripResult r;
  const auto stats = c.heat->statistics();
  std::printf("  (%zu nodes, CVODE steps %.0f, rhs %.0f, linear iterations %.0f, %.2f s)\n", c.grid.size(),
              stats.at("cvode.steps"), stats.at("cvode.rhs_evals"), stats.at("cvode.linear_iterations"),
              stats.at("heat.seconds"));
  const int jc = c.grid.ny / 2;
  for (int j = 0; j < c.grid.ny; ++j)
    for (int i = 0; i < c.grid.nx; ++i) {
      const double x = c.grid.x(i);
      if (x < 0 || x > h) continue;
      const double e = std::abs(T[c.grid.index(i, j)] - series(x, t_end, h, D, 300, 400));
      r.err_all = std::max(r.err_all, e);
      if (j == jc) r.err_centre = std::max(r.err_centre, e);
    }
  return r;
}
}  // namespace

TEST_CASE("pd_heat calibration: constant kernel 6k/(pi delta^3) in 2D", "[pd_heat][calibration]") {
  // The continuum calibration integrates over the disk; the HHB-weighted
  // stencil sum approximates that integral. The ratio must tend to 1 as m grows.
  double prev = 1e9;
  for (int m : {3, 4, 6, 8, 12, 16}) {
    HeatCase c(2e-3, 2e-3, 0.0, 0.4e-3, m, "{calibration: continuum}");
    const double ratio = c.heat->continuum_calibration_ratio();
    std::printf("calibration: m = %2d  k_discrete/k (continuum kappa) = %.6f\n", m, ratio);
    if (m >= 6) {
      // measured |1 - ratio| <= 0.6% for m >= 6 (HHB quadrature error of the
      // second moment); a 1.5% bound leaves room without hiding a wrong constant (a
      // factor error in 6/pi would be >= 10%).
      CHECK(std::abs(ratio - 1.0) < 0.015);
    }
    prev = ratio;
  }
  (void)prev;
  // The discrete calibration reproduces k exactly: apply the PD operator to
  // T = q x^2 + r y^2 and compare with k (2q + 2r) at interior nodes.
  HeatCase c(2e-3, 2e-3, 0.0, 0.2e-3, 6, "{}");
  std::vector<double> T(c.grid.size()), L(c.grid.size());
  const double q = 3e6, r = -1e6;  // K/m^2
  for (int j = 0; j < c.grid.ny; ++j)
    for (int i = 0; i < c.grid.nx; ++i) {
      const double x = c.grid.x(i), y = c.grid.y(j);
      T[c.grid.index(i, j)] = 400 + q * x * x + r * y * y;
    }
  c.heat->apply_conduction(T, L);
  const double k = c.mat.conductivity;
  const int R = c.stencil.m;
  double worst = 0;
  for (int j = R; j < c.grid.ny - R; ++j)
    for (int i = R; i < c.grid.nx - R; ++i) worst = std::max(worst, std::abs(L[c.grid.index(i, j)] - k * (2 * q + 2 * r)));
  // exact up to round-off of sums of ~136 terms of size kappa dV T/|xi| ~ 1e10 W/m^3
  CHECK(worst < 1e-6 * k * 2 * q * 1e3);
  CHECK(c.heat->discrete_conductivity() == Approx(k).epsilon(1e-12));
}

TEST_CASE("pd_heat 1D strip against the Fourier series", "[pd_heat][verification]") {
  // delta = 0.1 mm, m = 4 on a 2 mm strip; diffusion length at t = 1 s is
  // sqrt(D t) = 0.7 mm = 7 delta.
  // The prescribed layers extend the end temperatures as constants, not as
  // the smooth continuation of the solution: a volume constraint of this kind
  // is first order, the PD solution sees the ends shifted by O(delta). The
  // bound is delta |dT/dx| with the steady slope (To - Tb)/h = 50 K/mm, i.e.
  // 5 K at delta = 0.1 mm (measured: 0.48 delta (To - Tb)/h at t = 1 s).
  const double slope = 100.0 / 2e-3;
  for (double t : {0.5, 2.0}) {
    const auto r = run_strip(0.1e-3, 4, t);
    std::printf("strip: delta = 0.1 mm, m = 4, t = %.1f s: max error centre row %.4f K, all rows %.4f K\n", t,
                r.err_centre, r.err_all);
    CHECK(r.err_all < 0.1e-3 * slope);
  }
  std::vector<double> e;
  for (double d : {0.2e-3, 0.1e-3, 0.05e-3}) {
    const auto r = run_strip(d, 4, 1.0);
    std::printf("strip: delta = %.3f mm, m = 4, t = 1 s: max error centre %.4f K all %.4f K\n", d * 1e3, r.err_centre,
                r.err_all);
    CHECK(r.err_all < d * slope);
    e.push_back(r.err_all);
  }
  // first order: halving delta halves the error (measured rates 1.03, 1.02)
  for (std::size_t q = 1; q < e.size(); ++q) CHECK(std::log(e[q - 1] / e[q]) / std::log(2.0) > 0.9);
}
