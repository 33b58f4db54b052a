// Strain-energy density of a homogeneous strain at an interior node against
// classical plane stress with nu = 1/3 (the bond-based model's Poisson ratio):
//   W = E/(2(1-nu^2)) (e_xx^2 + e_yy^2 + 2 nu e_xx e_yy) + E/(1+nu) e_xy^2.
// With Eq. 8's c, the continuum PD energy equals it exactly; the discrete
// (HHB) sum approaches it as m grows.
#include <catch2/catch.hpp>
#include <cstdio>

#include "pmb_fixture.hpp"

using namespace pmbtest;

static double classical(double E, double exx, double eyy, double exy) {
  const double nu = 1.0 / 3.0;
  return E / (2 * (1 - nu * nu)) * (exx * exx + eyy * eyy + 2 * nu * exx * eyy) + E / (1 + nu) * exy * exy;
}

TEST_CASE("pmb strain-energy density vs classical plane stress, falling in m", "[pmb][verification]") {
  const double delta = 1e-3;
  const double e0 = 1e-6;  // small: geometric nonlinearity contributes O(e0) relative
  struct S { const char* name; double exx, eyy, exy; };
  const S states[] = {{"uniaxial", e0, 0, 0}, {"biaxial", e0, e0, 0}, {"shear", 0, 0, e0}, {"mixed", e0, -0.3 * e0, 0.7 * e0}};
  const int ms[] = {2, 3, 4, 6, 8, 12, 16};
  std::vector<double> worst;
  for (int m : ms) {
    const int half = m + 2;
    const double dx = delta / m;
    Plate p((2 * half + 1) * dx, (2 * half + 1) * dx, delta, m, -(half + 0.5) * dx, -(half + 0.5) * dx);
    p.prepare();
    const std::size_t N = p.N(), c = p.g.index(half, half);
    double w = 0;
    for (const S& s : states) {
      std::vector<double> u(2 * N);
      for (std::size_t n = 0; n < N; ++n) {
        const double x = p.g.xn(n), y = p.g.yn(n);
        u[n] = s.exx * x + s.exy * y;
        u[n + N] = s.exy * x + s.eyy * y;
      }
      const double W = p.model->energy_density(u, c), Wc = classical(p.mat.youngs_modulus, s.exx, s.eyy, s.exy);
      w = std::max(w, std::abs(W / Wc - 1));
    }
    worst.push_back(w);
  }
  std::printf("pmb SED vs classical plane stress (worst of 4 strain states):\n   m   rel.err   rate\n");
  for (std::size_t q = 0; q < worst.size(); ++q) {
    if (q == 0)
      std::printf("%4d  %.3e\n", ms[q], worst[q]);
    else
      std::printf("%4d  %.3e  %5.2f\n", ms[q], worst[q], std::log(worst[q - 1] / worst[q]) / std::log(double(ms[q]) / ms[q - 1]));
  }
  // measured (docs/verification.md): error at m = 16 is below that at m = 4,
  // at m = 3, and small in absolute terms; the HHB quadrature is not monotone
  // in m, so compare the trend, not each neighbour.
  CHECK(worst.back() < worst[2]);
  CHECK(worst.back() < worst[1]);
  CHECK(worst[3] < 0.05);      // m = 6 (the paper's) within 5 %
  CHECK(worst.back() < 0.01);  // m = 16 within 1 %
}
