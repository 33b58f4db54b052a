// Damage D_i (Eq. 11) over the force-carrying bonds, weighted by the HHB
// partial volumes (framework/grid/grid.hpp compute_damage), as the failure
// criteria see it.
#include <catch2/catch.hpp>
#include <cmath>

#include "failure_scene.hpp"
#include "failure_criteria.hpp"

using namespace peritherm;
using peritherm::test::Scene;

TEST_CASE("damage: a node with half its bonds (by HHB weight) broken has D = 1/2", "[failure][damage]") {
  Scene sc(15, 15, 3);  // m = 3: 24 force-carrying offsets, 4 of them with HHB factor < 1
  const Stencil& S = sc.stencil;
  const std::size_t c = sc.grid.index(7, 7);  // far enough from every edge (7 > m + 1)
  double all = 0, frac = 0;
  int n_frac = 0;
  for (int k = 0; k < S.force_count; ++k) {
    all += S.offsets[k].volume_factor;
    if (S.offsets[k].volume_factor < 1) frac += S.offsets[k].volume_factor, ++n_frac;
  }
  REQUIRE(S.force_count == 24);
  REQUIRE(n_frac == 4);  // |xi| = 2 sqrt(2) dx: factor 3.5 - 2 sqrt(2)
  std::vector<double> D(sc.N());

  SECTION("half of every opposite pair: half by weight and by count") {
    // Opposite offsets have equal weights, so breaking the owned one of each
    // pair removes exactly half of the weight.
    for (int k = 0; k < S.force_count; ++k)
      if (failure::owns_bond(S.offsets[k])) sc.bonds.break_bond(c, k);
    compute_damage(sc.grid, S, sc.bonds, D);
    CHECK(D[c] == Approx(0.5).margin(1e-14));  // sums of <= 24 terms: rounding ~1e-15
    // Its right neighbour lost one full-weight bond (the twin of (1, 0)).
    const std::size_t right = sc.grid.index(8, 7);
    CHECK(D[right] == Approx(1.0 / all).margin(1e-14));
  }
  SECTION("half the count but not half the weight: D follows the weights") {
    // Break the 4 partial-volume bonds and 8 full ones: 12 of 24 bonds.
    int full = 0;
    for (int k = 0; k < S.force_count; ++k) {
      if (S.offsets[k].volume_factor < 1) sc.bonds.break_bond(c, k);
      else if (full < 8) sc.bonds.break_bond(c, k), ++full;
    }
    compute_damage(sc.grid, S, sc.bonds, D);
    const double expect = (frac + 8) / all;  // Eq. 11 with dV weights
    CHECK(D[c] == Approx(expect).margin(1e-14));
    CHECK(std::abs(D[c] - 0.5) > 0.01);  // really differs from the count fraction 12/24
    // (With m = 3 the weights are 20 x 1 and 4 x f, f = 3.5 - 2 sqrt(2)
    // irrational, so "half by weight" forces 10 full + 2 partial = half the
    // count too; the first section is that case.)
  }
}

TEST_CASE("damage: an intact boundary node has D = 0, all bonds broken gives D = 1", "[failure][damage]") {
  Scene sc(9, 9, 3);
  std::vector<double> D(sc.N(), -1.0);
  compute_damage(sc.grid, sc.stencil, sc.bonds, D);
  for (double d : D) CHECK(d == 0.0);  // the denominator counts the bonds that exist
  const std::size_t corner = 0;
  for (int k = 0; k < sc.stencil.size(); ++k) sc.bonds.break_bond(corner, k);
  compute_damage(sc.grid, sc.stencil, sc.bonds, D);
  CHECK(D[corner] == Approx(1.0).margin(1e-15));
}
