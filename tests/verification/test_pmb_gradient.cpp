// The force of Eq. 12 is minus the gradient of the strain energy: with W the
// energy per unit thickness (J/m), dW/du_i = -F_i dV. Checked by central
// differences on a random perturbed state with a non-uniform temperature,
// broken bonds (a notch) and fixed nodes.
#include <catch2/catch.hpp>
#include <random>

#include "pmb_fixture.hpp"

using namespace pmbtest;

TEST_CASE("pmb force is minus the energy gradient (central differences)", "[pmb][verification]") {
  Plate p(2.4e-3, 1.6e-3, 0.4e-3, 4, 0.0, -0.8e-3);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> U(-1, 1);
  const std::size_t N = p.N();
  for (std::size_t n = 0; n < N; ++n) {
    p.T[n] = p.T_ref - 60 + 40 * U(rng);
    p.fixed[n] = p.g.xn(n) > 2.1e-3;
  }
  cut_bonds_crossing(p.g, p.st, p.bonds, 0.0, 0.05e-3, 0.9e-3, 0.3e-3);  // a notch from the left edge
  p.prepare();
  std::vector<double> u(2 * N), F(2 * N);
  // bond stretches of order 1e-3 (as in the quench) from a random field
  for (auto& v : u) v = 1e-3 * p.g.dx * U(rng);
  p.model->force(u, F);
  const double dV = p.g.node_volume();
  const double h = 1e-6 * p.g.dx;  // relative FD truncation (h/dx)^2 ~ 1e-12; round-off ~1e-10
  double num = 0, den = 0;
  int checked = 0;
  for (std::size_t d = 0; d < 2 * N; d += 3) {
    if (p.fixed[d % N]) continue;
    const double keep = u[d];
    u[d] = keep + h;
    const double Wp = p.model->energy(u);
    u[d] = keep - h;
    const double Wm = p.model->energy(u);
    u[d] = keep;
    const double g = (Wp - Wm) / (2 * h);
    num += (g + F[d] * dV) * (g + F[d] * dV);
    den += (F[d] * dV) * (F[d] * dV);
    ++checked;
  }
  const double rel = std::sqrt(num / den);
  INFO("checked " << checked << " dofs, relative error |dW/du + F dV| / |F dV| = " << rel);
  std::printf("pmb gradient check: %d dofs, relative error %.3e\n", checked, rel);
  CHECK(checked > 100);
  CHECK(rel < 1e-6);  // the bound; measured ~1e-9 (round-off of W differences)
}
