// bridging_bonds (Eq. 16): the truth table of (16a) x (16b), including zero
// and tiny velocity vectors and the exactly-120-degree case; enabled: false.
#include <catch2/catch.hpp>
#include <cmath>
#include <limits>

#include "failure_scene.hpp"
#include "failure_criteria.hpp"

using namespace peritherm;
using peritherm::test::Scene;

namespace {

// A 2 x 1 grid: nodes 0 and 1 joined by one force-carrying bond (1, 0).
struct Pair {
  Scene sc{2, 1, 3};
  void set(double D0, double D1, double v0x, double v0y, double v1x, double v1y) {
    sc.bonds = BondState(sc.grid, sc.stencil);
    const std::size_t N = sc.N();
    sc.fields.damage[0] = D0, sc.fields.damage[1] = D1;
    sc.fields.velocity[0] = v0x, sc.fields.velocity[N] = v0y;
    sc.fields.velocity[1] = v1x, sc.fields.velocity[N + 1] = v1y;
  }
  std::size_t run(FailureCriterion& c) {
    RunState st = sc.state();
    return c.apply(st);
  }
};

}  // namespace

TEST_CASE("bridging_bonds: Eq. 16 truth table", "[failure][bridging_bonds]") {
  auto& reg = peritherm::test::builtin_registry();
  Pair p;
  auto crit = peritherm::test::make_criterion(reg, "bridging_bonds", "{}", p.sc);  // d_min 0.3, 120 deg
  const double hi = 0.5, lo = 0.2;  // damage above / below d_min = 0.3
  const double a = 1e-9;            // a typical per-step displacement change (m)
  struct Row {
    const char* what;
    double D0, D1, v0x, v0y, v1x, v1y;
    std::size_t broken;
  };
  const Row rows[] = {
      {"both damaged, opposite (180 deg)", hi, hi, a, 0, -a, 0, 1},
      {"both damaged, 150 deg", hi, hi, a, 0, -a * std::sqrt(3.0) / 2, a / 2, 1},
      {"both damaged, 90 deg", hi, hi, a, 0, 0, a, 0},
      {"both damaged, parallel", hi, hi, a, 0, 2 * a, 0, 0},
      {"one below d_min, opposite", hi, lo, a, 0, -a, 0, 0},
      {"other below d_min, opposite", lo, hi, a, 0, -a, 0, 0},
      {"both below d_min, opposite", lo, lo, a, 0, -a, 0, 0},
      {"exactly d_min (strict >), opposite", 0.3, 0.3, a, 0, -a, 0, 0},
      {"zero velocity at one end", hi, hi, a, 0, 0, 0, 0},
      {"zero velocity at both ends", hi, hi, 0, 0, 0, 0, 0},
      {"subnormal velocity (below min_velocity)", hi, hi, 1e-310, 0, -1e-310, 0, 0},
      {"NaN velocity", hi, hi, std::numeric_limits<double>::quiet_NaN(), 0, -a, 0, 0},
  };
  for (const Row& r : rows) {
    INFO(r.what);
    p.set(r.D0, r.D1, r.v0x, r.v0y, r.v1x, r.v1y);
    CHECK(p.run(*crit) == r.broken);
    CHECK(p.sc.bonds.count_intact() == 2 - 2 * r.broken);
    for (double d : p.sc.fields.damage) CHECK(std::isfinite(d));
  }
}

TEST_CASE("bridging_bonds: exactly 120 degrees does not break (strict <)", "[failure][bridging_bonds]") {
  auto& reg = peritherm::test::builtin_registry();
  Pair p;
  auto crit = peritherm::test::make_criterion(reg, "bridging_bonds", "{}", p.sc);
  auto* bb = dynamic_cast<failure::BridgingBonds*>(crit.get());
  REQUIRE(bb);
  // cos(120 deg) is taken exactly as -0.5 (std::cos(2 pi / 3) = -0.49999999999999978,
  // which would turn "exactly 120" into "more than 120").
  CHECK(bb->cos_min() == -0.5);
  // v0 = (1, 0) and v1 = (-1/2, h) with h = fl(sqrt(3)/2): |v1| rounds to
  // exactly 1, so the computed cosine is exactly -1/2. Precondition checked.
  const double h = std::sqrt(3.0) / 2;
  REQUIRE(std::hypot(-0.5, h) == 1.0);
  for (double scale : {1.0, 0x1p-30, 0x1p+20}) {  // powers of two keep it exact
    INFO("scale " << scale);
    p.set(0.5, 0.5, scale, 0, -0.5 * scale, h * scale);
    CHECK(p.run(*crit) == 0);
  }
  // Just past 120 degrees breaks; just short of it does not. 1e-6 deg moves
  // the cosine by 1.5e-8, far above rounding (1e-16).
  for (double deg : {120.0 + 1e-6, 120.0 - 1e-6}) {
    const double t = deg * M_PI / 180;
    p.set(0.5, 0.5, 1e-9, 0, 1e-9 * std::cos(t), 1e-9 * std::sin(t));
    CHECK(p.run(*crit) == (deg > 120 ? 1u : 0u));
  }
}

TEST_CASE("bridging_bonds: parameters and switches", "[failure][bridging_bonds]") {
  auto& reg = peritherm::test::builtin_registry();
  Pair p;
  SECTION("enabled: false does nothing") {
    auto off = peritherm::test::make_criterion(reg, "bridging_bonds", "{enabled: false}", p.sc);
    p.set(0.9, 0.9, 1, 0, -1, 0);
    CHECK(p.run(*off) == 0);
    CHECK(p.sc.bonds.count_intact() == 2);
  }
  SECTION("d_min 0.25 (the paper's safer value) catches D = 0.29") {
    auto paper = peritherm::test::make_criterion(reg, "bridging_bonds", "{}", p.sc);
    auto safer = peritherm::test::make_criterion(reg, "bridging_bonds", "{d_min: 0.25}", p.sc);
    p.set(0.29, 0.6, 1e-9, 0, -1e-9, 0);
    CHECK(p.run(*paper) == 0);
    CHECK(p.run(*safer) == 1);
  }
  SECTION("theta_min 90 deg") {
    auto c = peritherm::test::make_criterion(reg, "bridging_bonds", "{theta_min: 90 deg}", p.sc);
    p.set(0.5, 0.5, 1e-9, 0, -1e-12, 1e-9);  // a little over 90 degrees
    CHECK(p.run(*c) == 1);
    p.set(0.5, 0.5, 1e-9, 0, 0, 1e-9);  // exactly 90: cos = 0, not < 0
    CHECK(p.run(*c) == 0);
  }
  SECTION("a velocity tiny against the largest one has no direction") {
    // On a wider grid: one far node moves by 1e-6 m, the pair by 1e-16 m
    // (1e-10 of it, below relative_min_velocity = 1e-9).
    Scene sc(4, 1, 3);
    auto c = peritherm::test::make_criterion(reg, "bridging_bonds", "{}", sc);
    const std::size_t N = sc.N();
    for (auto& d : sc.fields.damage) d = 0.5;
    sc.fields.velocity[0] = 1e-16, sc.fields.velocity[1] = -1e-16;
    sc.fields.velocity[3] = 0;
    sc.fields.velocity[N + 3] = 1e-6;  // at 90 degrees to the pair: breaks none of its bonds
    RunState st = sc.state();
    CHECK(c->apply(st) == 0);
    // Raised to 1e-14 (1e-8 of the largest), the same pair breaks.
    sc.fields.velocity[0] = 1e-14, sc.fields.velocity[1] = -1e-14;
    RunState st2 = sc.state();
    CHECK(c->apply(st2) == 1);
  }
  SECTION("schema rejects out-of-range values") {
    const auto* e = reg.find(PluginKind::Failure, "bridging_bonds");
    REQUIRE(e);
    Diagnostics diag;
    e->schema.validate(YAML::Load("{d_min: 1.5, theta_min: 0, enabled: 3}"), "failure[1]", "deck.yaml", diag, {"type"});
    CHECK(diag.size() == 3);
  }
}
