// Energy per unit length to break every bond crossing a straight line, with
// each bond at the critical stretch s0 of Eq. 10, against G0: Eq. 10 is
// derived so that the continuum integral gives exactly G0. Evaluated with
// the model's own energy: all bonds are put at stretch s0 by a uniform
// temperature (alpha (T - T_ref) = -s0 at u = 0), the line is cut with the
// kernel's cut_bonds_crossing, and the drop in stored energy along one
// interior row, divided by dx, is the energy per unit crack length.
//
// The continuum integral for the conical micromodulus is
//   G = 2 int_0^delta dz int_z^delta dxi int_0^acos(z/xi) dtheta (c/2)(1 - xi/delta) s0^2 xi * xi
//     = c s0^2 delta^4 / 20 = 9 E delta s0^2 / (5 pi)          (c of Eq. 8),
// so Eq. 10 gives G = G0 exactly only when its k equals E (the 3D bulk
// modulus E / (3 (1 - 2 nu)) at nu = 1/3). With k = 3E/4 (the 2D bulk
// modulus) G = 4/3 G0. The check below is against the continuum value of the
// s0 the model actually uses (so it holds for either reading), and the ratio
// G/G0 is printed; docs/verification.md discusses it.
#include <catch2/catch.hpp>
#include <cstdio>

#include "pmb_fixture.hpp"

using namespace pmbtest;

TEST_CASE("pmb energy to break bonds across a line vs G0 (Eq. 10), converging in m", "[pmb][verification]") {
  const double delta = 0.4e-3;
  const int ms[] = {2, 3, 4, 6, 8, 12, 16};
  std::vector<double> err;
  std::printf("pmb fracture energy across a line vs G0:\n   m   G/G0      G/G_cont  rel.err   rate\n");
  for (int m : ms) {
    const double dx = delta / m;
    const int nx = 4 * m + 4, ny = 4 * m + 4;
    Plate p(nx * dx, ny * dx, delta, m, 0.0, 0.0);
    const double s0 = p.model->critical_stretch_ref();
    for (auto& t : p.T) t = p.T_ref - s0 / p.mat.thermal_expansion;
    p.prepare();
    const std::size_t N = p.N();
    std::vector<double> u(2 * N, 0.0);
    const int j = ny / 2;
    auto row_energy = [&] {
      double e = 0;
      for (int i = 0; i < nx; ++i) e += p.model->energy_density(u, p.g.index(i, j)) * p.g.node_volume();
      return e;
    };
    const double before = row_energy();
    const double xc = (nx / 2) * dx;  // between two columns of nodes
    cut_bonds_crossing(p.g, p.st, p.bonds, xc, -1.0, xc, 1.0);
    p.prepare();
    const double G = (before - row_energy()) / dx;
    const double G0 = p.mat.fracture_energy.reference();
    const double Gc = 9 * p.mat.youngs_modulus * delta * s0 * s0 / (5 * M_PI);  // continuum value
    err.push_back(std::abs(G / Gc - 1));
    if (err.size() == 1)
      std::printf("%4d  %.6f  %.6f  %.3e\n", m, G / G0, G / Gc, err.back());
    else
      std::printf("%4d  %.6f  %.6f  %.3e  %5.2f\n", m, G / G0, G / Gc, err.back(),
                  std::log(err[err.size() - 2] / err.back()) / std::log(double(m) / ms[err.size() - 2]));
  }
  {
    Material mat;
    const double s0 = mat.critical_stretch(mat.fracture_energy.reference(), delta);
    const double ratio = 9 * mat.youngs_modulus * delta * s0 * s0 / (5 * M_PI) / mat.fracture_energy.reference();
    std::printf("continuum G / G0 with the kernel's Eq. 10 (k = %.4g E): %.6f\n",
                mat.eq10_modulus() / mat.youngs_modulus, ratio);
    // Eq. 10 reproduces G0 with k = E (the default); with k = 3E/4 the ratio is 4/3 (exact).
    CHECK(ratio == Approx(mat.youngs_modulus / mat.eq10_modulus()).epsilon(1e-12));
    CHECK(ratio == Approx(1.0).epsilon(1e-12));  // default reading of Eq. 10 keeps G0 exact
    Material m2;
    m2.eq10_bulk_2d = true;
    const double s2 = m2.critical_stretch(m2.fracture_energy.reference(), delta);
    CHECK(9 * m2.youngs_modulus * delta * s2 * s2 / (5 * M_PI) / m2.fracture_energy.reference() == Approx(4.0 / 3.0).epsilon(1e-12));
  }
  // Trend, not monotone decrease (the HHB quadrature error oscillates in m):
  CHECK(err.back() < err[1]);
  CHECK(err[3] < 0.05);      // m = 6 within 5 %
  CHECK(err.back() < 0.02);  // m = 16 within 2 %
}
