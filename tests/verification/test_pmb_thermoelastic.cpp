// A classical thermoelastic solution approached as delta -> 0 at fixed m:
// Goodier's thermoelastic displacement potential. In plane stress, u = grad phi
// with  Laplace(phi) = (1 + nu) alpha (T - T_ref)  satisfies the equilibrium
// equations exactly (no body force). We take phi = A cos(kx) cos(ky) on the
// square [-L/2, L/2]^2, so alpha dT = -(3/4) 2 k^2 phi (nu = 1/3), and hold a
// layer of thickness delta outside the square at the exact displacement
// (fixed nodes); the PD solution inside is computed exactly (Newton + sparse
// LU) and compared with u = grad phi.
#include <catch2/catch.hpp>
#include <cstdio>
#include <cstdlib>

#include "pmb_fixture.hpp"

using namespace pmbtest;

TEST_CASE("pmb vs Goodier thermoelastic solution as delta -> 0 at m = 3 (fixed-m floor)", "[pmb][verification]") {
  const double L = 1e-3, k = M_PI / L;
  const int m = std::getenv("PMB_M") ? std::atoi(std::getenv("PMB_M")) : 3;
  const double strain = 1e-6;  // max |grad grad phi|: keeps geometric nonlinearity at ~1e-6
  const double A = strain / (k * k);
  std::vector<int> divs = {4, 8, 16};
  if (std::getenv("PMB_DIVS")) divs.push_back(std::atoi(std::getenv("PMB_DIVS")));
  std::vector<double> err, hs;
  std::printf("pmb vs Goodier potential (m = %d): delta/L   max rel. error   rate\n", m);
  for (int dv : divs) {
    const double delta = L / dv, dx = delta / m;
    const double ext = L + 2 * delta;
    Plate p(ext, ext, delta, m, -ext / 2, -ext / 2);
    REQUIRE(std::abs(p.g.dx - dx) < 1e-12 * dx);
    const std::size_t N = p.N();
    std::vector<double> ue(2 * N), u(2 * N);
    const double a = p.mat.thermal_expansion;
    for (std::size_t n = 0; n < N; ++n) {
      const double x = p.g.xn(n), y = p.g.yn(n);
      const double phi = A * std::cos(k * x) * std::cos(k * y);
      ue[n] = -A * k * std::sin(k * x) * std::cos(k * y);
      ue[n + N] = -A * k * std::cos(k * x) * std::sin(k * y);
      p.T[n] = p.T_ref + (0.75 * (-2 * k * k * phi)) / a;  // alpha dT = Laplace(phi) / (1 + nu)
      p.fixed[n] = std::abs(x) > L / 2 || std::abs(y) > L / 2;
    }
    p.prepare();
    for (std::size_t n = 0; n < N; ++n) {  // start: exact in the layer, zero inside
      u[n] = p.fixed[n] ? ue[n] : 0.0;
      u[n + N] = p.fixed[n] ? ue[n + N] : 0.0;
    }
    REQUIRE(newton_direct(p, u) > 0);
    double e = 0, ref = 0, e2 = 0, r2 = 0;
    for (std::size_t n = 0; n < N; ++n) {
      if (p.fixed[n]) continue;
      e = std::max({e, std::abs(u[n] - ue[n]), std::abs(u[n + N] - ue[n + N])});
      ref = std::max({ref, std::abs(ue[n]), std::abs(ue[n + N])});
      e2 += std::pow(u[n] - ue[n], 2) + std::pow(u[n + N] - ue[n + N], 2);
      r2 += ue[n] * ue[n] + ue[n + N] * ue[n + N];
    }
    std::printf("      (rms rel. error %.3e)\n", std::sqrt(e2 / r2));
    err.push_back(e / ref);
    hs.push_back(delta);
    if (err.size() == 1)
      std::printf("   %8.4f   %.3e\n", delta / L, err.back());
    else
      std::printf("   %8.4f   %.3e   %5.2f\n", delta / L, err.back(),
                  std::log(err[err.size() - 2] / err.back()) / std::log(hs[hs.size() - 2] / hs.back()));
  }
  // Effective Poisson ratio of the discrete stencil, nu_h = C_1122 / C_1111
  // with C ~ sum_k mu_k vf_k |xi_k| e e e e: the fixed-m limit (delta -> 0)
  // solves classical thermoelasticity with this slightly anisotropic tensor,
  // not with nu = 1/3 (Tian & Du 2013), which bounds the error from below.
  {
    Stencil st = Stencil::build(1.0, m);
    double c1111 = 0, c1122 = 0, c1212 = 0;
    for (int q = 0; q < st.force_count; ++q) {
      const auto& o = st.offsets[q];
      const double w = o.micromodulus * o.volume_factor * o.length, ex = o.xi_x / o.length, ey = o.xi_y / o.length;
      c1111 += w * ex * ex * ex * ex, c1122 += w * ex * ex * ey * ey;
    }
    c1212 = c1122;  // Cauchy relation of bond-based models
    std::printf("   stencil m = %d: nu_h = C1122/C1111 = %.5f (1/3 expected), anisotropy (C11-C12-2C66)/C11 = %.2e\n", m,
                c1122 / c1111, (c1111 - c1122 - 2 * c1212) / c1111);
  }
  // Measured (docs/verification.md): 4.1e-3, 3.6e-3, 5.0e-3 (5.3e-3 at L/32):
  // the error settles at the fixed-m floor from nu_h, so no positive rate is
  // asserted. Bound: every level within 1 % of the classical solution.
  for (double e : err) CHECK(e < 1e-2);
  CHECK(err[1] < err[0]);  // the nonlocal O(delta^2) part still shows from L/4 to L/8
}
