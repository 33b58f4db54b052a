// Bonds break only between solves (DESIGN: follow MOOSE, not LAMMPS): a
// solve never sees a bond-state change, not even inside a line-search trial.
// A MechanicsModel wrapper records the bond state at every force, force_dot
// and energy call of an NCG solve and asserts it is constant; between solves
// critical_stretch breaks bonds and the next solve again sees a frozen state
// (the run.resolve loop of the driver, in miniature).
#include <catch2/catch.hpp>
#include <cmath>
#include <functional>

#include "failure_scene.hpp"

using namespace peritherm;
using peritherm::test::Scene;

namespace {

std::size_t bond_hash(const BondState& b) {
  std::size_t h = 1469598103934665603ull;
  for (auto w : b.words()) h = (h ^ w) * 1099511628211ull;
  return h;
}

class Recording final : public MechanicsModel {
 public:
  Recording(MechanicsModel& inner, const BondState& bonds) : m_(inner), b_(bonds) {}
  void prepare(const RunState& s) override { m_.prepare(s); }
  std::size_t dofs() const override { return m_.dofs(); }
  void force(std::span<const double> u, std::span<double> F) override {
    record();
    m_.force(u, F);
  }
  double force_dot(std::span<const double> u, std::span<const double> d, std::span<double> F) override {
    record();
    return m_.force_dot(u, d, F);
  }
  double energy(std::span<const double> u) override {
    record();
    return m_.energy(u);
  }
  void thermal_expansion_guess(std::span<double> u) override { m_.thermal_expansion_guess(u); }
  double spring_constant() const override { return m_.spring_constant(); }
  double grid_spacing() const override { return m_.grid_spacing(); }
  double critical_stretch_ref() const override { return m_.critical_stretch_ref(); }
  double node_volume() const override { return m_.node_volume(); }
  long force_evaluations() const override { return m_.force_evaluations(); }

  std::vector<std::size_t> counts, hashes;

 private:
  void record() {
    counts.push_back(b_.count_intact());
    hashes.push_back(bond_hash(b_));
  }
  MechanicsModel& m_;
  const BondState& b_;
};

}  // namespace

TEST_CASE("failure: an NCG solve never sees a bond-state change (bonds break between solves only)",
          "[failure][solver]") {
  auto& reg = peritherm::test::builtin_registry();
  const Registry::Entry* me = reg.find(PluginKind::Mechanics, "pmb");
  const Registry::Entry* se = reg.find(PluginKind::Solver, "ncg");
  if (!me || !se) {
    WARN("pmb or ncg is not registered: skipping the frozen-bond solve test");
    return;
  }
  // A 3 mm x 2.4 mm plate, delta = 0.3 mm, m = 3; the right quarter fixed
  // (as the inactive region is); a cold left strip (quench) pulls bonds
  // beyond s0 near the cold edge.
  Scene sc(30, 24, 3);
  const std::size_t N = sc.N();
  for (std::size_t n = 0; n < N; ++n) {
    const double x = sc.grid.xn(n);
    sc.fields.T[n] = sc.T_ref - 400.0 * std::exp(-x / 0.4e-3);
    sc.fields.fixed[n] = x > 2.25e-3 ? 1 : 0;
  }
  // A pre-notch so the state is not pristine.
  cut_bonds_crossing(sc.grid, sc.stencil, sc.bonds, 0.0, 0.0, 0.5e-3, 0.0);
  Diagnostics diag;
  Params mp = me->schema.validate(YAML::Load("{}"), "mechanics", "test", diag, {"type"});
  Params sp = se->schema.validate(YAML::Load("{on_failure: continue}"), "solver", "test", diag, {"type"});
  REQUIRE(diag.empty());
  auto model = me->mechanics(mp, sc.setup());
  auto solver = se->solver(sp, sc.setup());
  auto crit = peritherm::test::make_criterion(reg, "critical_stretch", "{}", sc);
  Recording rec(*model, sc.bonds);

  RunState st = sc.state();
  rec.prepare(st);
  rec.thermal_expansion_guess(sc.fields.u);  // the paper's initial guess
  for (std::size_t n = 0; n < N; ++n)
    if (sc.fields.fixed[n]) sc.fields.u[n] = sc.fields.u[N + n] = 0;
  std::size_t total_broken = 0;
  int solves = 0;
  for (int round = 0; round < 4; ++round) {
    rec.prepare(st);
    rec.counts.clear(), rec.hashes.clear();
    const std::size_t before = sc.bonds.count_intact(), h_before = bond_hash(sc.bonds);
    const SolveReport rep = solver->solve(rec, sc.fields.u, st);
    ++solves;
    INFO("round " << round << ": " << rep.status << ", " << rep.iterations << " iterations");
    REQUIRE(rec.counts.size() > 2);  // it did evaluate forces (line searches included)
    for (std::size_t i = 0; i < rec.counts.size(); ++i) {
      CHECK(rec.counts[i] == before);
      CHECK(rec.hashes[i] == h_before);
    }
    CHECK(bond_hash(sc.bonds) == h_before);  // nor did the solver change it at the end
    // Between solves: the criterion may break bonds.
    compute_damage(sc.grid, sc.stencil, sc.bonds, sc.fields.damage);
    const std::size_t broken = crit->apply(st);
    total_broken += broken;
    CHECK(sc.bonds.count_intact() == before - 2 * broken);
    if (broken == 0) break;
  }
  INFO(solves << " solves, " << total_broken << " bonds broken between them");
  CHECK(total_broken > 0);  // the scene really exercises breaking between solves
}
