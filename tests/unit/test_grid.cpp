// Grid, stencil, bond bits and pre-cracks.
#include <catch2/catch.hpp>

#include <array>
#include <cstdint>
#include <cmath>
#include <vector>

#include "grid/grid.hpp"

using namespace peritherm;

TEST_CASE("the stencil has 136 offsets for m = 6, the 108 inside delta first", "[grid][stencil]") {
  const Stencil s = Stencil::build(0.4e-3, 6);
  CHECK(s.size() == 136);
  CHECK(s.force_count == 108);
  for (int k = 0; k < s.size(); ++k) {
    const auto& o = s.offsets[k];
    CHECK((k < s.force_count) == (o.micromodulus > 0));
    CHECK(o.length <= s.horizon + 0.5 * s.dx + 1e-15);
    // HHB: full inside delta - dx/2, linear ramp to 0 at delta + dx/2 (exact formula)
    const double expect = o.length <= s.horizon - 0.5 * s.dx
                              ? 1.0
                              : std::clamp((s.horizon + 0.5 * s.dx - o.length) / s.dx, 0.0, 1.0);
    CHECK(o.volume_factor == Approx(expect).margin(1e-15));
    const auto& b = s.offsets[o.opposite];
    CHECK(b.di == -o.di);
    CHECK(b.dj == -o.dj);
  }
}

TEST_CASE("bonds to positions outside the plate start cleared", "[grid][bonds]") {
  const Grid g = Grid::rectangle(2e-3, 1e-3, 0.4e-3 / 4, 0.0, -0.5e-3);
  const Stencil s = Stencil::build(0.4e-3, 4);
  BondState b(g, s);
  std::size_t expected = 0;
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i)
      for (int k = 0; k < s.size(); ++k) {
        const int ii = i + s.offsets[k].di, jj = j + s.offsets[k].dj;
        const bool inside = ii >= 0 && ii < g.nx && jj >= 0 && jj < g.ny;
        CHECK(b.intact(g.index(i, j), k) == inside);
        expected += inside;
      }
  CHECK(b.count_intact() == expected);
  // Breaking clears both halves.
  const std::size_t n = g.index(5, 5);
  REQUIRE(b.break_bond(n, 0));
  CHECK_FALSE(b.intact(b.neighbour(n, 0), s.offsets[0].opposite));
  CHECK(b.count_intact() == expected - 2);
  CHECK_FALSE(b.break_bond(n, 0));
}

TEST_CASE("a 45-degree notch through node centres leaves no node with only collinear bonds", "[grid][precrack]") {
  // w = 10 mm, delta = 0.4 mm, m = 6: the paper's grid; the notch from (0, 0)
  // at 45 degrees passes exactly through node centres (i, j = i + 75).
  const double delta = 0.4e-3, dx = delta / 6;
  const Grid g = Grid::rectangle(3e-3, 10e-3, dx, 0.0, -5e-3);
  const Stencil s = Stencil::build(delta, 6);
  BondState b(g, s);
  const double L = 1e-3, a = M_PI / 4;
  const std::size_t cut = cut_bonds_crossing(g, s, b, 0, 0, L * std::cos(a), L * std::sin(a));
  CHECK(cut > 0);
  int on_line = 0;
  for (int i = 0; i < g.nx; ++i) {
    const int j = i + 75;
    if (g.x(i) > 0.6e-3) break;
    REQUIRE(std::abs(g.y(j) - g.x(i)) < 1e-12);  // the node is on the crack line
    ++on_line;
    const std::size_t n = g.index(i, j);
    // The node keeps off-axis bonds to its own side of the crack, never only
    // bonds along the crack (a loose, singular mode: with "touching counts as
    // crossing" every off-axis bond of such a node was cut). Near the left
    // edge its side has few neighbours, so the bound is an absolute 10.
    const BondState uncut(g, s);
    int off_axis = 0, off_axis_before = 0;
    for (int k = 0; k < s.force_count; ++k) {
      if (s.offsets[k].di == s.offsets[k].dj) continue;
      off_axis += b.intact(n, k);
      off_axis_before += uncut.intact(n, k);
    }
    CHECK(off_axis >= 10);
    CHECK(off_axis <= off_axis_before);
  }
  CHECK(on_line >= 5);
  // Bonds are cut symmetrically (each break clears both halves): the count is even.
  std::size_t intact_before = BondState(g, s).count_intact();
  CHECK(intact_before - b.count_intact() == 2 * cut);
}

TEST_CASE("damage of Eq. 11 counts the HHB weights of existing bonds", "[grid][damage]") {
  const Grid g = Grid::rectangle(4e-3, 4e-3, 0.1e-3, 0.0, -2e-3);
  const Stencil s = Stencil::build(0.4e-3, 4);
  BondState b(g, s);
  std::vector<double> D(g.size());
  compute_damage(g, s, b, D);
  for (double d : D) CHECK(d == 0.0);  // boundary nodes too: the denominator is their existing bonds
  const std::size_t n = g.index(20, 20);
  for (int k = 0; k < s.force_count; ++k) b.break_bond(n, k);
  compute_damage(g, s, b, D);
  CHECK(D[n] == Approx(1.0).margin(1e-15));
}

// cut_bonds_crossing tests only the nodes within the longest bond of the pre-crack's bounding box
// (session 24: the whole-grid scan took 0.9 s at 405,000 nodes). The same bonds must break as when
// every bond of every node is tested with the same crossing test, for cracks of every direction, through
// node centres and along grid lines, partly or wholly outside the plate, and of zero length.
TEST_CASE("a pre-crack cuts the bonds the whole-grid test finds", "[grid][precrack]") {
  const Grid g = Grid::rectangle(4e-3, 2e-3, 0.4e-3 / 6, 0.0, -1.0e-3);
  const Stencil s = Stencil::build(0.4e-3, 6);
  const double c = g.x(20), r = g.y(15);  // a node centre
  const std::vector<std::array<double, 4>> cracks = {
      {0.0, 0.0, 1.0e-3, 0.0},                  // the paper's notch along the centre line
      {c, r, c + 1.3e-3, r + 1.3e-3},           // 45 degrees through node centres
      {c, r, c, r + 0.9e-3},                    // vertical through node centres
      {g.x(3) + 0.5 * g.dx, -1.2e-3, g.x(3) + 0.5 * g.dx, 1.2e-3},  // along a grid line, through the plate
      {-1e-3, -0.3e-3, 2.2e-3, 0.45e-3},        // slanted, starting outside
      {3.5e-3, 0.5e-3, 6.0e-3, 3.0e-3},         // ending outside
      {-3e-3, 3e-3, -1e-3, 5e-3},               // wholly outside
      {c, r, c, r},                             // a point on a node
      {1.234e-3, 0.321e-3, 1.234e-3 + 1e-9, 0.321e-3 + 2e-9},  // nearly a point
  };
  for (const auto& k : cracks) {
    INFO("crack (" << k[0] << ", " << k[1] << ") - (" << k[2] << ", " << k[3] << ")");
    BondState fast(g, s), ref(g, s);
    const std::size_t n_fast = cut_bonds_crossing(g, s, fast, k[0], k[1], k[2], k[3]);
    std::size_t n_ref = 0;
    for (std::size_t n = 0; n < g.size(); ++n)
      for (int q = 0; q < s.size(); ++q) {
        if (!ref.intact(n, q)) continue;
        const auto& o = s.offsets[q];
        if (bond_crosses_segment(g.xn(n), g.yn(n), g.xn(n) + o.xi_x, g.yn(n) + o.xi_y, k[0], k[1], k[2], k[3]))
          n_ref += ref.break_bond(n, q);
      }
    CHECK(n_fast == n_ref);
    CHECK(std::vector<std::uint32_t>(fast.words().begin(), fast.words().end()) ==
          std::vector<std::uint32_t>(ref.words().begin(), ref.words().end()));
  }
  // the notch cuts something (else the comparison above would be empty)
  BondState b(g, s);
  CHECK(cut_bonds_crossing(g, s, b, 0.0, 0.0, 1.0e-3, 0.0) > 0);
}
