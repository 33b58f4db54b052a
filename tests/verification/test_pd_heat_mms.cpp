// pd_heat verification (b) a 2D manufactured solution through the C++ source
// hook, and (c) convergence to the classical solution as delta -> 0 at fixed m.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <vector>

#include "pd_heat_fixture.hpp"

using namespace pd_heat_test;

namespace {
// T = T0 + A g(t) phi(x) psi(y), phi = sin^4(pi x / h) on [0, h] (0 outside),
// psi = cos^4(pi y / w) on [-w/2, w/2], g = 1 - exp(-t / tau).
// phi and its first three derivatives vanish at x = 0, h, so the constant
// T0 in the prescribed layers is the smooth extension of the solution; psi'
// and psi'' ... vanish at the free edges y = +-w/2 (zero flux, and no PD
// surface error from a missing first-order term).
struct Mms {
  double h = 2e-3, w = 2e-3, T0 = 350, A = 50, tau = 0.5;
  double a() const { return M_PI / h; }
  double b() const { return M_PI / w; }
  double phi(double x) const { return (x <= 0 || x >= h) ? 0.0 : std::pow(std::sin(a() * x), 4); }
  double phi2(double x) const {
    if (x <= 0 || x >= h) return 0.0;
    const double s = std::sin(a() * x), c = std::cos(a() * x);
    return 4 * a() * a() * (3 * s * s * c * c - s * s * s * s);
  }
  double psi(double y) const { return std::pow(std::cos(b() * y), 4); }
  double psi2(double y) const {
    const double s = std::sin(b() * y), c = std::cos(b() * y);
    return 4 * b() * b() * (3 * c * c * s * s - c * c * c * c);
  }
  double g(double t) const { return 1 - std::exp(-t / tau); }
  double gdot(double t) const { return std::exp(-t / tau) / tau; }
  double T(double x, double y, double t) const { return T0 + A * g(t) * phi(x) * psi(y); }
  // s = rho c dT/dt - k lap T  (W/m^3)
  double source(double x, double y, double t, double rc, double k) const {
    return rc * A * gdot(t) * phi(x) * psi(y) - k * A * g(t) * (phi2(x) * psi(y) + phi(x) * psi2(y));
  }
};

struct Err {
  double max = 0, l2 = 0;
};
Err run_mms(double delta, int m, const std::string& calibration, double t_end = 1.0) {
  const Mms s;
  const double dx = delta / m;
  const int layer = m + 1;
  HeatCase c(s.h + 2 * layer * dx, s.w, -layer * dx, delta, m,
             "{bath: prescribed, gap_mode: adiabatic, oven: prescribed, gap: " + std::to_string(s.h) +
                 ", T_bath: 350, T_oven: 350, rtol: 1.0e-9, atol: 1.0e-7, calibration: " + calibration + "}");
  const double rc = c.mat.density * c.mat.heat_capacity, k = c.mat.conductivity;
  c.heat->set_source([&](double x, double y, double t) { return s.source(x, y, t, rc, k); });
  std::vector<double> T(c.grid.size());
  StepInfo st;
  st.front = 0;
  c.heat->evaluate(st, T);
  st.step = 1, st.time = t_end;
  c.heat->evaluate(st, T);
  Err e;
  double sum = 0;
  long n = 0;
  for (int j = 0; j < c.grid.ny; ++j)
    for (int i = 0; i < c.grid.nx; ++i) {
      const double x = c.grid.x(i), y = c.grid.y(j);
      if (x < 0 || x > s.h) continue;
      const double d = T[c.grid.index(i, j)] - s.T(x, y, t_end);
      e.max = std::max(e.max, std::abs(d));
      sum += d * d;
      ++n;
    }
  e.l2 = std::sqrt(sum / n);
  return e;
}
}  // namespace

TEST_CASE("pd_heat 2D manufactured solution", "[pd_heat][verification]") {
  // delta = 0.1 mm, m = 4: the amplitude A g(1 s) = 43 K. The constant
  // kernel's consistency error is (3/80) k delta^2 lap^2 T (docs/heat.md); on
  // the harmonics cos(2ax), cos(4ax) of sin^4 (a = pi/h) that is
  // (3/80) delta^2 (2a)^2 A/2 + (3/80) delta^2 (4a)^2 A/8 ~ 0.16 K, and the HHB
  // quadrature of the fourth moment adds the same order. Measured 0.32 K;
  // bound 0.5 K (1.2 % of the amplitude).
  const Err e = run_mms(0.1e-3, 4, "discrete");
  std::printf("mms: delta = 0.1 mm, m = 4: max error %.5f K, rms %.5f K\n", e.max, e.l2);
  CHECK(e.max < 0.5);
}

TEST_CASE("pd_heat delta-convergence at fixed m", "[pd_heat][verification][convergence]") {
  const int m = 3;
  const std::vector<double> deltas{0.4e-3, 0.2e-3, 0.1e-3, 0.05e-3};
  std::vector<double> ed, ec;
  for (double d : deltas) {
    ed.push_back(run_mms(d, m, "discrete").max);
    ec.push_back(run_mms(d, m, "continuum").max);
  }
  std::printf("convergence (2D MMS, m = %d, t = 1 s, max error over the strip):\n", m);
  std::printf("  delta(mm)   discrete(K)  rate    continuum(K)  rate\n");
  for (std::size_t q = 0; q < deltas.size(); ++q) {
    double rd = 0, rcn = 0;
    if (q > 0) {
      rd = std::log(ed[q - 1] / ed[q]) / std::log(deltas[q - 1] / deltas[q]);
      rcn = std::log(ec[q - 1] / ec[q]) / std::log(deltas[q - 1] / deltas[q]);
    }
    std::printf("  %8.3f   %10.5f  %5.2f   %10.5f  %5.2f\n", deltas[q] * 1e3, ed[q], rd, ec[q], rcn);
  }
  // Discrete calibration: second order (measured rates in docs/verification.md);
  // require >= 1.7 on the finest pair (the asymptotic rate is 2: the interior
  // consistency error is O(delta^2), the layers extend the solution smoothly).
  const std::size_t L = deltas.size() - 1;
  const double rate = std::log(ed[L - 1] / ed[L]) / std::log(2.0);
  CHECK(rate > 1.7);
  CHECK(ed[L] < ed[0]);
}
