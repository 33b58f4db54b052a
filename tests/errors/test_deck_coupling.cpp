// Two-way thermal coupling (issue 21): `check` (the deck reader and the plugin
// constructors it runs) refuses incompatible combinations with a clear message.
#include <catch2/catch.hpp>

#include "core/log.hpp"
#include "run/simulation.hpp"
#include "support/deck_errors.hpp"
#include "support/skip.hpp"

using namespace peritherm;
using namespace peritherm::deck_test;

namespace {
const char* const kAnalytical = R"(domain:
  length: 4 mm
  width: 2 mm
  horizon: 0.4 mm
  m: 3
thermal:
  type: analytical
cold_front: {start: 1 mm, increment: 0.01 mm, speed: 0.1 mm/s}
active_region: {mode: front, inactive_beyond: 2 mm}
run:
  steps: 2
)";
}  // namespace

TEST_CASE("two-way coupling with a prescribed field is refused by name", "[deck][errors][two_way]") {
  for (const char* field : {"analytical", "tabulated"}) {
    const std::string deck = replace(kAnalytical, "type: analytical", std::string("type: ") + field);
    // written in the deck ...
    auto d = errors_of(replace(deck, "type: " + std::string(field), "type: " + std::string(field) + "\n  coupling: two_way"));
    REQUIRE(d.size() == 1);
    CHECK(has(d, "deck.yaml:8:13: thermal.coupling: the " + std::string(field) +
                     " field prescribes the temperature (T does not depend on the cracks), so it has no "
                     "'coupling' key and cannot be coupled two-way"));
    CHECK(has(d, "needs a computed field, 'thermal: {type: pd_heat, coupling: two_way}'"));
    // ... or on the command line
    auto s = errors_of(deck, {"thermal.coupling=two_way"});
    REQUIRE(s.size() == 1);
    CHECK(has(s, "--set thermal.coupling=two_way: thermal.coupling: the " + std::string(field) + " field prescribes"));
  }
  // one_way is refused as well (a key that would do nothing), naming the reason.
  auto o = errors_of(replace(kAnalytical, "type: analytical", "type: analytical\n  coupling: one_way"));
  REQUIRE(o.size() == 1);
  CHECK(has(o, "one-way by construction (remove the key)"));
}

TEST_CASE("pd_heat accepts two-way coupling, and refuses it with the partial ring", "[deck][errors][two_way]") {
  Registry reg = make_registry();
  if (!reg.find(PluginKind::Thermal, "pd_heat")) peritherm_test::skip("pd_heat not built (no SUNDIALS)");
  const std::string deck = replace(kAnalytical, "type: analytical", "type: pd_heat\n  coupling: two_way");
  CHECK(errors_of(deck).empty());
  Log log(Log::Quiet);
  {
    // The kernel hands the bond state to the field (Setup::bonds): the problem builds.
    Simulation sim(load_deck_string(deck, "deck.yaml", ".", {}, reg), reg, log);
    CHECK(sim.grid().size() > 0);
  }
  // heat_bonds: all_offsets with two_way: the constructor (which check runs) refuses it.
  const std::string bad = replace(deck, "coupling: two_way", "coupling: two_way\n  heat_bonds: all_offsets");
  try {
    Simulation sim(load_deck_string(bad, "deck.yaml", ".", {}, reg), reg, log);
    FAIL("two_way with heat_bonds: all_offsets was accepted");
  } catch (const InputError& e) {
    CHECK(std::string(e.what()).find("thermal.heat_bonds: coupling: two_way needs heat_bonds: force_carrying") !=
          std::string::npos);
  }
}
