// critical_stretch (Eqs. 9-10, G0(T) of Eq. A2): a bond just below s0(T)
// survives and just above breaks, at two temperatures; thermal stretch is
// subtracted with T_avg = (T_i + T_j)/2; enabled: false does nothing; the
// result does not depend on the thread count.
#include <omp.h>

#include <catch2/catch.hpp>

#include "failure_scene.hpp"

using namespace peritherm;
using peritherm::test::Scene;

namespace {

// Two nodes along x joined by the offset (1, 0) bond (length dx), plus the
// rest of a 2 x 1 grid's bonds (none other exists: ny = 1, nx = 2).
// Sets u so that the (1, 0) bond has mechanical stretch `seff` with node
// temperatures T0, T1.
void set_pair(Scene& sc, double seff, double T0, double T1) {
  const double alpha = sc.material.thermal_expansion;
  const double Tavg = 0.5 * (T0 + T1);
  const double s = seff + alpha * (Tavg - sc.T_ref);  // Eq. 9: s - alpha (T_avg - T_ref) = seff
  std::fill(sc.fields.u.begin(), sc.fields.u.end(), 0.0);
  sc.fields.u[1] = s * sc.grid.dx;  // u_x of node 1; |xi + eta| = dx (1 + s)
  sc.fields.T[0] = T0;
  sc.fields.T[1] = T1;
}

}  // namespace

TEST_CASE("critical_stretch: just below s0(T) survives, just above breaks, at two temperatures",
          "[failure][critical_stretch]") {
  auto& reg = peritherm::test::builtin_registry();
  Scene sc(2, 1, 3);
  sc.material.fracture_energy.temperature_dependent = true;  // Eq. A2
  const int k = sc.offset(1, 0);
  REQUIRE(k >= 0);
  REQUIRE(k < sc.stencil.force_count);
  auto crit = peritherm::test::make_criterion(reg, "critical_stretch", "{}", sc);
  const double delta = sc.stencil.horizon;
  // Two temperatures of the bond (the ends differ by 20 K, so T_avg matters).
  // The margin 1e-9 relative is far above the rounding of the stretch
  // (|xi + eta| and u/dx are computed to ~1e-16 relative) and far below any
  // physical resolution.
  const double margin = 1e-9;
  for (double Tavg : {350.0, 450.0}) {
    const double s0 = sc.material.critical_stretch(sc.material.fracture_energy.at(Tavg), delta);
    INFO("T_avg = " << Tavg << " K, s0 = " << s0);
    for (double f : {1 - margin, 1 + margin}) {
      sc.bonds = BondState(sc.grid, sc.stencil);
      set_pair(sc, s0 * f, Tavg - 10, Tavg + 10);
      RunState st = sc.state();
      const std::size_t broken = crit->apply(st);
      if (f < 1) {
        CHECK(broken == 0);
        CHECK(sc.bonds.intact(0, k));
      } else {
        CHECK(broken == 1);
        CHECK_FALSE(sc.bonds.intact(0, k));
        CHECK_FALSE(sc.bonds.intact(1, sc.stencil.offsets[k].opposite));  // the twin half too
      }
    }
  }
  // G0(T) falls with T (Eq. A2), so s0(450 K) < s0(350 K): a stretch between
  // them breaks the hot bond and keeps the cooler one.
  const double s_hot = sc.material.critical_stretch(sc.material.fracture_energy.at(450.0), delta);
  const double s_cold = sc.material.critical_stretch(sc.material.fracture_energy.at(350.0), delta);
  REQUIRE(s_hot < s_cold * (1 - 1e-3));
  const double mid = 0.5 * (s_hot + s_cold);
  sc.bonds = BondState(sc.grid, sc.stencil);
  set_pair(sc, mid, 345, 355);
  RunState st1 = sc.state();
  CHECK(crit->apply(st1) == 0);
  set_pair(sc, mid, 445, 455);
  RunState st2 = sc.state();
  CHECK(crit->apply(st2) == 1);
}

TEST_CASE("critical_stretch: constant G0, thermal expansion, compression, fixed s0",
          "[failure][critical_stretch]") {
  auto& reg = peritherm::test::builtin_registry();
  Scene sc(2, 1, 3);
  const int k = sc.offset(1, 0);
  auto crit = peritherm::test::make_criterion(reg, "critical_stretch", "{}", sc);
  const double s0 = sc.material.critical_stretch(sc.material.fracture_energy.G0, sc.stencil.horizon);

  SECTION("a cold bond's thermal contraction counts as stretch") {
    // All of the stretch is free thermal contraction: s = alpha (T - T_ref) < 0
    // gives s_eff = 0 at any temperature, so a cold bond at rest never breaks.
    set_pair(sc, 0.0, 300, 300);
    RunState st = sc.state();
    CHECK(crit->apply(st) == 0);
    // Held at its reference length while 200 K colder: s_eff = alpha * 200 K.
    // That exceeds s0 when 9e-6 * 200 = 1.8e-3 >= s0.
    std::fill(sc.fields.u.begin(), sc.fields.u.end(), 0.0);
    const double dT = 1.01 * s0 / sc.material.thermal_expansion;  // 1% above s0
    sc.fields.T[0] = sc.fields.T[1] = sc.T_ref - dT;
    RunState st2 = sc.state();
    CHECK(crit->apply(st2) == 1);
    CHECK_FALSE(sc.bonds.intact(0, k));
  }
  SECTION("compression never breaks") {
    set_pair(sc, -10 * s0, 400, 400);
    RunState st = sc.state();
    CHECK(crit->apply(st) == 0);
  }
  SECTION("a given s0 overrides Eq. 10") {
    auto fixed = peritherm::test::make_criterion(reg, "critical_stretch", "{s0: 0.001}", sc);
    set_pair(sc, 0.001 * (1 - 1e-9), 400, 400);
    RunState st = sc.state();
    CHECK(fixed->apply(st) == 0);
    set_pair(sc, 0.001 * (1 + 1e-9), 400, 400);
    RunState st2 = sc.state();
    CHECK(fixed->apply(st2) == 1);
  }
  SECTION("enabled: false does nothing") {
    auto off = peritherm::test::make_criterion(reg, "critical_stretch", "{enabled: false}", sc);
    set_pair(sc, 10 * s0, 400, 400);
    const std::size_t before = sc.bonds.count_intact();
    RunState st = sc.state();
    CHECK(off->apply(st) == 0);
    CHECK(sc.bonds.count_intact() == before);
    CHECK(crit->apply(st) == 1);  // the same state does break with it on
  }
}

TEST_CASE("critical_stretch: a strained plate breaks exactly the bonds over s0, independent of threads",
          "[failure][critical_stretch]") {
  auto& reg = peritherm::test::builtin_registry();
  Scene sc(20, 14, 3);
  sc.material.fracture_energy.temperature_dependent = true;
  sc.T_ref = 400;
  auto crit = peritherm::test::make_criterion(reg, "critical_stretch", "{}", sc);
  const std::size_t N = sc.N();
  // A smooth, non-uniform field: u_x = e x^2 / L, u_y = 0; T varying in x.
  const double L = sc.grid.length();
  const double s0_ref = sc.material.critical_stretch(sc.material.fracture_energy.at(400), sc.stencil.horizon);
  for (std::size_t n = 0; n < N; ++n) {
    const double x = sc.grid.xn(n);
    sc.fields.u[n] = 1.5 * s0_ref * x * x / L;
    sc.fields.T[n] = 380 + 40 * x / L;  // thermal stretch within +-0.45 s0
  }
  // Expected set, computed here independently (same formulas, written out).
  const Material& mat = sc.material;
  std::vector<std::pair<std::size_t, int>> expect;
  std::size_t candidates = 0;
  for (std::size_t n = 0; n < N; ++n)
    for (int k = 0; k < sc.stencil.force_count; ++k) {
      const auto& o = sc.stencil.offsets[k];
      if (!(o.dj > 0 || (o.dj == 0 && o.di > 0)) || !sc.bonds.intact(n, k)) continue;
      ++candidates;
      const std::size_t j = sc.bonds.neighbour(n, k);
      const double ex = o.xi_x + sc.fields.u[j] - sc.fields.u[n], ey = o.xi_y + sc.fields.u[N + j] - sc.fields.u[N + n];
      const double s = (std::sqrt(ex * ex + ey * ey) - o.length) / o.length;
      const double Ta = 0.5 * (sc.fields.T[n] + sc.fields.T[j]);
      const double se = s - mat.thermal_expansion * (Ta - sc.T_ref);
      const double s0 = mat.critical_stretch(mat.fracture_energy.at(Ta), sc.stencil.horizon);
      // No bond within 1e-9 of its threshold, so rounding cannot flip one.
      REQUIRE(std::abs(se - s0) > 1e-9 * s0);
      if (se >= s0) expect.emplace_back(n, k);
    }
  REQUIRE(expect.size() > 10);               // a mix of broken ...
  REQUIRE(expect.size() < candidates - 10);  // ... and intact bonds

  const int saved = omp_get_max_threads();
  std::vector<std::uint32_t> words[2];
  for (int t : {1, 2}) {
    omp_set_num_threads(t);
    sc.bonds = BondState(sc.grid, sc.stencil);
    RunState st = sc.state();
    CHECK(crit->apply(st) == expect.size());
    for (auto [n, k] : expect) {
      CHECK_FALSE(sc.bonds.intact(n, k));
      CHECK_FALSE(sc.bonds.intact(sc.bonds.neighbour(n, k), sc.stencil.offsets[k].opposite));
    }
    BondState fresh(sc.grid, sc.stencil);
    CHECK(sc.bonds.count_intact() == fresh.count_intact() - 2 * expect.size());
    words[t - 1].assign(sc.bonds.words().begin(), sc.bonds.words().end());
    RunState again = sc.state();
    CHECK(crit->apply(again) == 0);  // idempotent: nothing left to break
  }
  omp_set_num_threads(saved);
  CHECK(words[0] == words[1]);
}
