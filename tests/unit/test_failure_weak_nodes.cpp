// weak_nodes: a node whose intact bonds leave it (neighbours held) a smallest
// stiffness below min_stiffness_ratio of an intact node's loses its bonds.
// Reference: the eigenvalues of the node's 2 x 2 bond stiffness from Eigen's
// SelfAdjointEigenSolver, built here from the stencil (not from the law's
// coefficients), against the criterion's square-root-free test.
#include <Eigen/Dense>
#include <catch2/catch.hpp>
#include <cmath>
#include <functional>
#include <vector>

#include "failure_criteria.hpp"
#include "failure_scene.hpp"

using namespace peritherm;
using peritherm::test::Scene;

namespace {

// lambda_min of sum over the intact force-carrying bonds k of node n (or every
// force-carrying offset: all = true) of g vf / |xi| e e^T.
double lambda_min(const Scene& sc, std::size_t n, bool all = false) {
  Eigen::Matrix2d K = Eigen::Matrix2d::Zero();
  for (int k = 0; k < sc.stencil.force_count; ++k) {
    if (!all && !sc.bonds.intact(n, k)) continue;
    const StencilOffset& o = sc.stencil.offsets[k];
    const Eigen::Vector2d e(o.xi_x / o.length, o.xi_y / o.length);
    K += o.micromodulus * o.volume_factor / o.length * e * e.transpose();
  }
  return Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(K).eigenvalues()(0);
}

std::size_t intact_of(const Scene& sc, std::size_t n) {
  std::size_t c = 0;
  for (int k = 0; k < sc.stencil.force_count; ++k) c += sc.bonds.intact(n, k) ? 1 : 0;
  return c;
}

// Keep only the bonds of node n for which keep(di, dj) holds.
void strip(Scene& sc, std::size_t n, const std::function<bool(int, int)>& keep) {
  for (int k = 0; k < sc.stencil.size(); ++k)
    if (!keep(sc.stencil.offsets[k].di, sc.stencil.offsets[k].dj)) sc.bonds.break_bond(n, k);
}

std::string ratio_yaml(double r) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "{min_stiffness_ratio: %.17g}", r);
  return buf;
}

}  // namespace

TEST_CASE("weak_nodes: an intact plate loses nothing, edges and corners included", "[failure][weak_nodes]") {
  auto& reg = peritherm::test::builtin_registry();
  for (int m : {3, 6}) {
    Scene sc(4 * m, 3 * m, m);
    // The weakest intact node is a corner: its lambda_min is 0.30 (m = 3) and
    // 0.22 (m = 6) of an interior node's (0.5 at a straight edge), above the
    // largest ratio the schema allows (0.2), so no intact plate breaks a bond
    // at any setting.
    const double full = lambda_min(sc, 0, true);
    double worst = 1;
    for (std::size_t n = 0; n < sc.N(); ++n) worst = std::min(worst, lambda_min(sc, n) / full);
    INFO("m " << m << ": weakest intact node " << worst);
    CHECK(worst > 0.2);
    auto c = peritherm::test::make_criterion(reg, "weak_nodes", "{min_stiffness_ratio: 0.2}", sc);
    const std::size_t before = sc.bonds.count_intact();
    RunState st = sc.state();
    CHECK(c->apply(st) == 0);
    CHECK(sc.bonds.count_intact() == before);
  }
}

TEST_CASE("weak_nodes: a node on one line of bonds loses them all, both halves", "[failure][weak_nodes]") {
  auto& reg = peritherm::test::builtin_registry();
  Scene sc(11, 11, 3);
  const std::size_t n = 5 * 11 + 5;  // the centre node: every offset reaches the grid
  // Only the bonds along x remain (dj = 0): no stiffness across, lambda_min = 0.
  strip(sc, n, [](int, int dj) { return dj == 0; });
  // di = +-1, +-2 (|di| = 3 lies on the horizon: g = 0, not force-carrying)
  REQUIRE(intact_of(sc, n) == 4);
  REQUIRE(lambda_min(sc, n) == Approx(0.0).margin(1e-12));
  const std::size_t before = sc.bonds.count_intact();  // counts halves
  auto c = peritherm::test::make_criterion(reg, "weak_nodes", "{}", sc);
  RunState st = sc.state();
  CHECK(c->apply(st) == 4);
  CHECK(intact_of(sc, n) == 0);
  CHECK(sc.bonds.count_intact() == before - 8);  // each bond's two halves
  // The neighbours lost only their bond to n: none of them became weak here,
  // so a second round breaks nothing (and a node with no bond is not weak).
  RunState st2 = sc.state();
  CHECK(c->apply(st2) == 0);
}

TEST_CASE("weak_nodes: the threshold is lambda_min against an intact node's (Eigen reference)",
          "[failure][weak_nodes]") {
  auto& reg = peritherm::test::builtin_registry();
  // Nodes with bonds in a narrowing fan about +x (|dj| <= a |di|, di > 0):
  // lambda_min / lambda_full from Eigen, then the criterion at a ratio 1e-9
  // (relative) above it breaks the node's bonds and 1e-9 below it does not.
  // 1e-9 is far above the rounding of either computation (1e-15 relative).
  const double slopes[] = {0.0, 0.5, 1.0, 1.5};
  int tested = 0;
  for (double a : slopes) {
    for (int side : {+1, -1}) {
      Scene sc(11, 11, 3);
      const std::size_t n = 5 * 11 + 5;
      strip(sc, n, [a](int di, int dj) { return di > 0 && std::abs(dj) <= a * di; });
      const double r = lambda_min(sc, n) / lambda_min(sc, n, true);
      INFO("slope " << a << " ratio " << r << " side " << side);
      if (r < 1e-6) continue;  // slope 0: only collinear bonds (the case above)
      const std::size_t bonds = intact_of(sc, n);
      REQUIRE(bonds > 0);
      auto c = peritherm::test::make_criterion(reg, "weak_nodes", ratio_yaml(r * (1 + side * 1e-9)), sc);
      RunState st = sc.state();
      const std::size_t broken = c->apply(st);
      CHECK(broken == (side > 0 ? bonds : 0u));
      ++tested;
    }
  }
  CHECK(tested == 6);  // the three fans with a stiffness across, from both sides
}

TEST_CASE("weak_nodes: switches and the schema's range", "[failure][weak_nodes]") {
  auto& reg = peritherm::test::builtin_registry();
  Scene sc(11, 11, 3);
  strip(sc, 60, [](int, int dj) { return dj == 0; });
  auto off = peritherm::test::make_criterion(reg, "weak_nodes", "{enabled: false}", sc);
  RunState st = sc.state();
  CHECK(off->apply(st) == 0);
  CHECK(intact_of(sc, 60) == 4);
  const auto* e = reg.find(PluginKind::Failure, "weak_nodes");
  REQUIRE(e);
  for (const char* bad : {"{min_stiffness_ratio: 0}", "{min_stiffness_ratio: 0.5}", "{min_stiffness_ratio: -1}",
                          "{enabled: 3}", "{ratio: 0.01}"}) {
    INFO(bad);
    Diagnostics diag;
    e->schema.validate(YAML::Load(bad), "failure[2]", "deck.yaml", diag, {"type"});
    CHECK(diag.size() == 1);
  }
}
