// pd_heat verification (d): the plate moving into the bath settles, in the
// front frame, to the steady 1D moving-fin profile
//   D T'' + v T' - beta(xi) (T - T_env) = 0,   xi = x - x_front,
//   beta = h_water / (b rho c) in the bath (xi < 0), h_air / (b rho c) in the gap,
//   T(h) = T_oven (prescribed oven), T -> T_bath far into the bath,
// solved here by central finite differences on a fine grid.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "pd_heat_fixture.hpp"

using namespace pd_heat_test;

namespace {
struct FinParams {
  double v = 0.5e-3, gap = 5e-3, b = 1e-3, Hw = 2000, Ha = 20, Tb = 293.15, To = 428.15;
};

// Steady fin profile on [-Lb, gap], n points; returns (xi, T).
void fin_profile(const FinParams& f, double D, double rc, double Lb, int n, std::vector<double>& xi,
                 std::vector<double>& T) {
  const double d = (f.gap + Lb) / (n - 1);
  xi.resize(n), T.assign(n, 0.0);
  std::vector<double> lo(n), di(n), up(n), rhs(n);
  for (int q = 0; q < n; ++q) {
    xi[q] = -Lb + q * d;
    if (q == 0 || q == n - 1) {
      di[q] = 1, lo[q] = up[q] = 0, rhs[q] = q == 0 ? f.Tb : f.To;
      continue;
    }
    const double beta = (xi[q] < 0 ? f.Hw : f.Ha) / (f.b * rc);
    lo[q] = D / (d * d) - f.v / (2 * d);
    up[q] = D / (d * d) + f.v / (2 * d);
    di[q] = -2 * D / (d * d) - beta;
    rhs[q] = -beta * f.Tb;  // T_env = T_bath in the bath and T_air = T_bath in the gap
  }
  for (int q = 1; q < n; ++q) {  // Thomas algorithm
    const double m = lo[q] / di[q - 1];
    di[q] -= m * up[q - 1];
    rhs[q] -= m * rhs[q - 1];
  }
  T[n - 1] = rhs[n - 1] / di[n - 1];
  for (int q = n - 2; q >= 0; --q) T[q] = (rhs[q] - up[q] * T[q + 1]) / di[q];
}

double interp(const std::vector<double>& x, const std::vector<double>& y, double at) {
  if (at <= x.front()) return y.front();
  if (at >= x.back()) return y.back();
  const std::size_t q = static_cast<std::size_t>(std::upper_bound(x.begin(), x.end(), at) - x.begin()) - 1;
  const double s = (at - x[q]) / (x[q + 1] - x[q]);
  return (1 - s) * y[q] + s * y[q + 1];
}
}  // namespace

TEST_CASE("pd_heat moving plate settles to the 1D moving-fin profile", "[pd_heat][verification][fin]") {
  const FinParams f;
  const double delta = 0.2e-3;
  const int m = 3;
  const double front0 = 2e-3, t_end = 30.0, inc = 0.1e-3;
  const double length = front0 + f.v * t_end + f.gap + 2e-3, width = 2e-3;
  char yaml[512];
  std::snprintf(yaml, sizeof yaml,
                "{bath: convective, gap_mode: convective, oven: prescribed, h_water: %g, h_air: %g, thickness: %g, "
                "gap: %g, T_bath: %g, T_oven: %g, rtol: 1.0e-6, atol: 1.0e-4, restart: on_region_change}",
                f.Hw, f.Ha, f.b, f.gap, f.Tb, f.To);
  HeatCase c(length, width, 0.0, delta, m, yaml, f.v, front0, inc);
  const double D = c.diffusivity(), rc = c.mat.density * c.mat.heat_capacity;
  std::vector<double> xi, Tf;
  fin_profile(f, D, rc, 12e-3, 40001, xi, Tf);

  std::vector<double> T(c.grid.size()), Tprev;
  const int steps = static_cast<int>(std::lround(f.v * t_end / inc));
  const int jc = c.grid.ny / 2;
  double where = 0;
  auto centre_error = [&](const std::vector<double>& TT, double front) {
    double e = 0;
    for (int i = 0; i < c.grid.nx; ++i) {
      const double s = c.grid.x(i) - front;
      if (s < -8e-3 || s > f.gap) continue;
      const double d = std::abs(TT[c.grid.index(i, jc)] - interp(xi, Tf, s));
      if (d > e) e = d, where = s;
    }
    return e;
  };
  // slopes of the fin profile at the water line and at the oven entrance
  const double slope_oven = (interp(xi, Tf, f.gap) - interp(xi, Tf, f.gap - 1e-5)) / 1e-5;
  const double slope_max = [&] {
    double s = 0;
    for (std::size_t q = 1; q < xi.size(); ++q) s = std::max(s, std::abs(Tf[q] - Tf[q - 1]) / (xi[q] - xi[q - 1]));
    return s;
  }();
  double e_mid = 0;
  for (int k = 0; k <= steps; ++k) {
    StepInfo st;
    st.step = k, st.steps = steps, st.front = c.front.at(k), st.time = c.front.time_at(k);
    c.heat->evaluate(st, T);
    if (k == steps / 2) e_mid = centre_error(T, st.front);
  }
  const double e_end = centre_error(T, c.front.at(steps));
  std::printf("fin: largest error at xi = %.3f mm; profile slope at the oven %.1f K/mm, max slope %.1f K/mm\n",
              where * 1e3, slope_oven * 1e-3, slope_max * 1e-3);
  const auto stats = c.heat->statistics();
  std::printf("fin: v = %.2f mm/s, delta = %.2f mm, m = %d: max |T_pd - T_fin| on the centre row: %.4f K at t = %.0f s, "
              "%.4f K at t = %.0f s (T_oven - T_bath = %.0f K); CVODE steps %.0f, rhs %.0f, reinits %.0f\n",
              f.v * 1e3, delta * 1e3, m, e_mid, t_end / 2, e_end, t_end, f.To - f.Tb, stats.at("cvode.steps"),
              stats.at("cvode.rhs_evals"), stats.at("cvode.reinits"));
  CHECK(e_end < 1.0);
  CHECK(e_end <= e_mid + 1e-3);
}

// The same comparison against the tabulated moving-fin profile shipped in
// data/thermal/ (data/thermal/generator/make_profiles), with its parameters: per-face
// coefficients h_c (beta = 2 h_c / (rho c e)), so pd_heat's per-plate-area
// coefficient is 2 h_c; rho c = k / D = 2e6 J/(m^3 K); convective oven.
TEST_CASE("pd_heat moving plate matches the shipped fin profile (v = 0.5 mm/s)", "[pd_heat][verification][fin]") {
  const std::string path = std::string(PERITHERM_SOURCE_DIR) + "/data/thermal/profile_v0.5.dat";
  std::ifstream in(path);
  if (!in) {
    WARN("no " << path << ": comparison skipped");
    return;
  }
  std::vector<double> xi, Tf;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ls(line);
    double x, t;
    if (ls >> x >> t) xi.push_back(x * 1e-3), Tf.push_back(t + 273.15);
  }
  REQUIRE(xi.size() > 100);
  const double v = 0.5e-3, gap = 5e-3, delta = 0.1e-3;
  const int m = 3;
  const double front0 = 2e-3, t_end = 12.0, inc = 0.1e-3;
  const double length = front0 + v * t_end + gap + 5e-3, width = 0.5e-3;
  HeatCase c(length, width, 0.0, delta, m,
             "{bath: convective, gap_mode: convective, oven: convective, h_water: 2000, h_air: 20, h_oven: 20, "
             "thickness: 0.15e-3, gap: 5.0e-3, T_bath: 293.15, T_air: 360.65, T_oven: 428.15, rtol: 1.0e-6, "
             "atol: 1.0e-4, restart: on_region_change}",
             v, front0, inc);
  // The fixture's material is the kernel default (rho c = 2.05e6); rebuild with the file's
  // rho c = 2e6 (D = 0.5 mm^2/s with k = 1 W/(m K)).
  c.mat.heat_capacity = 2e6 / c.mat.density;
  Setup s{c.grid, c.stencil, c.mat, c.front, "", c.log};
  c.heat = std::make_unique<PdHeat>(heat_params("{bath: convective, gap_mode: convective, oven: convective, "
                                                "h_water: 2000, h_air: 20, h_oven: 20, thickness: 0.15e-3, "
                                                "gap: 5.0e-3, T_bath: 293.15, T_air: 360.65, T_oven: 428.15, "
                                                "rtol: 1.0e-6, atol: 1.0e-4, restart: on_region_change}"),
                                    s);
  std::vector<double> T(c.grid.size());
  const int steps = static_cast<int>(std::lround(v * t_end / inc));
  for (int k = 0; k <= steps; ++k) {
    StepInfo st;
    st.step = k, st.front = c.front.at(k), st.time = c.front.time_at(k);
    c.heat->evaluate(st, T);
  }
  const int jc = c.grid.ny / 2;
  double e = 0, where = 0;
  for (int i = 0; i < c.grid.nx; ++i) {
    const double s = c.grid.x(i) - c.front.at(steps);
    if (s < -front0 + 1e-3 || s > gap + 4e-3) continue;
    const double d = std::abs(T[c.grid.index(i, jc)] - interp(xi, Tf, s));
    if (d > e) e = d, where = s;
  }
  std::printf("fin (data/thermal/profile_v0.5.dat): delta = %.2f mm, m = %d: max |T_pd - T_file| = %.4f K at xi = %.3f "
              "mm after %.0f s\n",
              delta * 1e3, m, e, where * 1e3, t_end);
  // The file's profile is itself a 1D FD solution (0.005 mm) printed to 1e-4
  // degC and sampled every 0.5 mm far from the front (linear interpolation
  // error there is small: the profile is flat). Measured 3.2 K near the water
  // line (xi ~ 0.9 mm): the bath decay length here is only 0.3 mm = 3 delta
  // (beta_water = 6.7 1/s), so the O(delta^2) PD error is larger than in the
  // case above, and 12 s is 4 relaxation times of the gap (a residual
  // transient of a few % of the initial misfit). Bound 4 K (3 % of the 135 K span).
  CHECK(e < 4.0);
}
