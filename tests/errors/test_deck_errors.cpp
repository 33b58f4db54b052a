// Error tests: each bad deck and the message it must produce (MOOSE-style
// RunException tests). Every message carries file:line:column and the key path.
#include <catch2/catch.hpp>

#include "core/error.hpp"
#include "input/deck.hpp"
#include "support/deck_errors.hpp"
#include "run/builtin.hpp"
#include "support/test_plugins.hpp"

using namespace peritherm;

using namespace peritherm::deck_test;


TEST_CASE("a valid deck loads and resolves every default", "[deck]") {
  Registry reg = make_registry();
  Deck d = load_deck_string(kGood, "deck.yaml", ".", {}, reg);
  CHECK(d.domain.real("horizon") == Approx(0.4e-3).epsilon(1e-15));
  CHECK(d.thermal.params.real("value") == Approx(303.15).epsilon(1e-15));  // degC converted once
  CHECK(d.domain.integer("m") == 3);
  CHECK(d.run.real("checkpoint_minutes") == 10.0);  // default filled in
  const std::string y = d.resolved_yaml();
  CHECK(y.find("max_rounds: 20") != std::string::npos);
  // The resolved deck is itself a valid deck that resolves to the same text.
  Deck again = load_deck_string(y, "resolved.yaml", ".", {}, reg);
  CHECK(again.resolved_yaml() == y);
}

TEST_CASE("a misspelled key is reported with line, column, path and a suggestion", "[deck][errors]") {
  auto d = errors_of(replace(kGood, "  horizon: 0.4 mm", "  horizn: 0.4 mm"));
  REQUIRE(d.size() == 2);  // the unknown key and the now-missing required one
  CHECK(has(d, "deck.yaml:4:3: domain.horizn: unknown key 'horizn'; did you mean 'horizon'?"));
  CHECK(has(d, "domain.horizon: missing required key 'horizon'"));
}

TEST_CASE("wrong types, ranges, units and choices are all reported together", "[deck][errors]") {
  std::string t = replace(kGood, "m: 3", "m: three");
  t = replace(t, "width: 2 mm", "width: 2 parsec");
  t = replace(t, "steps: 2", "steps: -4");
  t = replace(t, "mode: all", "mode: al");
  auto d = errors_of(t);
  REQUIRE(d.size() == 4);
  CHECK(has(d, "deck.yaml:5:6: domain.m: expected an integer, got 'three'"));
  CHECK(has(d, "domain.width: unknown unit 'parsec' for a length (known: m, cm, mm, um)"));
  CHECK(has(d, "run.steps: value -4 is out of range [0, 100000000]"));
  CHECK(has(d, "active_region.mode: 'al' is not one of: all | front; did you mean 'all'?"));
}

TEST_CASE("out-of-range values name the allowed range", "[deck][errors]") {
  auto d = errors_of(replace(kGood, "m: 3", "m: 1"));
  REQUIRE(d.size() == 1);
  CHECK(d[0].str() == "deck.yaml:5:6: domain.m: value 1 is out of range [2, 24]");
  d = errors_of(replace(kGood, "horizon: 0.4 mm", "horizon: -0.4 mm"));
  REQUIRE(d.size() == 1);
  CHECK(has(d, "domain.horizon: value -0.4 mm (= -0.0004 m) is out of range (0, inf)"));
}

TEST_CASE("unknown plugin types and sections suggest the closest name", "[deck][errors]") {
  auto d = errors_of(replace(kGood, "type: test_constant", "type: test_constnat"));
  REQUIRE(d.size() == 1);
  CHECK(has(d, "deck.yaml:7:9: thermal.type: unknown thermal field type 'test_constnat'"));
  CHECK(has(d, "did you mean 'test_constant'?"));
  d = errors_of(std::string(kGood) + "ouptut:\n  directory: x\n");
  REQUIRE(d.size() == 1);
  CHECK(has(d, "deck.yaml:13:1: ouptut: unknown section 'ouptut'; did you mean 'output'?"));
}

TEST_CASE("missing sections and keys", "[deck][errors]") {
  auto d = errors_of("domain:\n  length: 1 mm\n");
  CHECK(has(d, "domain.width: missing required key 'width'"));
  CHECK(has(d, "domain.horizon: missing required key 'horizon'"));
  CHECK(has(d, "thermal: missing required section 'thermal'"));
  CHECK(errors_of("").size() == 1);
  CHECK(has(errors_of(""), "the deck is empty"));
  CHECK(has(errors_of("- a\n- b\n"), "the deck must be a map of sections"));
}

TEST_CASE("YAML syntax errors and duplicate keys carry their position", "[deck][errors]") {
  auto d = errors_of("domain:\n  length: [1, 2\n");
  REQUIRE(d.size() == 1);
  CHECK(has(d, "YAML syntax error"));
  CHECK(d[0].mark.line >= 2);
  d = errors_of(replace(kGood, "  m: 3\n", "  m: 3\n  m: 4\n"));
  REQUIRE(d.size() == 1);
  CHECK(has(d, "deck.yaml:6:3: domain.m: duplicate key (first given at line 5)"));
}

TEST_CASE("command-line overrides (--set) are applied before validation", "[deck]") {
  Registry reg = make_registry();
  Deck d = load_deck_string(kGood, "deck.yaml", ".", {"domain.m=4", "thermal.value=400", "run.resolve=true"}, reg);
  CHECK(d.domain.integer("m") == 4);
  CHECK(d.thermal.params.real("value") == 400.0);
  CHECK(d.run.boolean("resolve"));
  auto e = errors_of(kGood, {"domain.m=zero"});
  REQUIRE(e.size() == 1);
  CHECK(has(e, "domain.m: expected an integer, got 'zero'"));
  CHECK(has(errors_of(kGood, {"nonsense"}), "expected --set key.path=value"));
  CHECK(has(errors_of(kGood, {"domain.m.x=3"}), "domain.m.x: 'domain.m' is a value, not a section"));
}

TEST_CASE("a run whose inactive region would vanish is rejected", "[deck][errors]") {
  std::string t = replace(kGood, "mode: all", "mode: front\n  inactive_beyond: 2 mm");
  t = replace(t, "steps: 2", "steps: 200");  // front travels 3 mm: 3 + 2 > 4 - dx
  t += "cold_front:\n  start: 0 mm\n  increment: 0.015 mm\n";
  auto d = errors_of(t);
  REQUIRE(d.size() == 1);
  CHECK(has(d, "cold_front.start: the inactive region would vanish before the last step"));
}

TEST_CASE("plugin libraries that do not exist are clear errors", "[deck][errors][plugins]") {
  auto d = errors_of(std::string("plugins: [/nonexistent/libx.so]\n") + kGood);
  REQUIRE(d.size() == 1);
  CHECK(has(d, "deck.yaml:1:11: plugins: plugin library '/nonexistent/libx.so' not found"));
}

TEST_CASE("the registry rejects duplicate names", "[registry]") {
  Registry reg = make_registry();
  CHECK_THROWS_AS(testing::register_test_plugins(reg), InputError);
}
