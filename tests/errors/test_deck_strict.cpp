// Issue 20 item 2: `check` rejects everything `run` would reject, with the
// deck position (exit 2), and refuses silently wrong input. Each case is a
// deck the loader used to accept (or reported without a position).
#include <unistd.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>

#include "core/error.hpp"
#include "core/log.hpp"
#include "input/deck.hpp"
#include "support/deck_errors.hpp"
#include "run/builtin.hpp"
#include "run/simulation.hpp"
#include "support/test_plugins.hpp"

using namespace peritherm;
namespace fs = std::filesystem;

using namespace peritherm::deck_test;

namespace {

// As errors_of, and builds the problem as `check` does (plugin constructors,
// the thermal field at the first and last step).
std::vector<Diagnostic> check_errors_of(const std::string& text, std::vector<std::string> sets = {}) {
  Registry reg = make_registry();
  Log log(Log::Quiet);
  try {
    Deck d = load_deck_string(text, "deck.yaml", ".", sets, reg);
    Simulation sim(std::move(d), reg, log);
  } catch (const InputError& e) {
    return e.items();
  }
  return {};
}

std::vector<std::string> warnings_of(const std::string& text, std::vector<std::string> sets = {}) {
  Registry reg = make_registry();
  return load_deck_string(text, "deck.yaml", ".", sets, reg).warnings;
}

std::string all(const std::vector<Diagnostic>& d) {
  std::string s;
  for (const auto& x : d) s += x.str() + "\n";
  return s;
}

bool has(const std::vector<std::string>& w, const std::string& needle) {
  for (const auto& x : w)
    if (x.find(needle) != std::string::npos) return true;
  return false;
}

}  // namespace

TEST_CASE("unknown output field names are deck errors at the list entry", "[deck][errors][strict]") {
  auto d = errors_of(std::string(kGood) + "output:\n  fields: [damage, temprature]\n");
  INFO(all(d));
  REQUIRE(d.size() == 1);
  CHECK(d[0].str() ==
        "deck.yaml:14:20: output.fields[1]: unknown output field 'temprature' (known: displacement, velocity, "
        "temperature, damage, fixed); did you mean 'temperature'?");
  // A field listed twice is also refused.
  d = errors_of(std::string(kGood) + "output:\n  fields: [damage, damage]\n");
  REQUIRE(d.size() == 1);
  CHECK_THAT(d[0].str(), Catch::Contains("output.fields[1]: output field 'damage' is listed twice"));
  CHECK(errors_of(std::string(kGood) + "output:\n  fields: [damage, temperature]\n").empty());
}

TEST_CASE("an active region that leaves nothing to solve is a deck error", "[deck][errors][strict]") {
  // The inactive region covers the whole plate at step 0 (front + inactive_beyond < first node).
  std::string t = replace(kGood, "active_region:\n  mode: all",
                          "cold_front: {start: -20 mm, increment: 0.01 mm}\nactive_region:\n  mode: front\n"
                          "  inactive_beyond: 5 mm");
  auto d = errors_of(t);
  INFO(all(d));
  REQUIRE(d.size() == 1);
  CHECK_THAT(d[0].str(), Catch::StartsWith("deck.yaml:9:21: cold_front.start: nothing to solve at step 0"));
  CHECK_THAT(d[0].str(), Catch::Contains("the inactive region covers the whole plate"));
  // freeze_behind freezing everything at the last step (mode all).
  t = replace(kGood, "active_region:\n  mode: all",
              "cold_front: {start: 0 mm, increment: 3 mm}\nactive_region:\n  mode: all\n  freeze_behind: 0.5 mm");
  d = errors_of(t);
  INFO(all(d));
  REQUIRE(d.size() == 1);
  CHECK_THAT(d[0].str(), Catch::Contains("cold_front.start: nothing to solve at step 2"));
  CHECK_THAT(d[0].str(), Catch::Contains("the frozen region covers the whole plate"));
  // A frozen + inactive window narrower than dx.
  t = replace(kGood, "active_region:\n  mode: all",
              "cold_front: {start: 0.6 mm, increment: 0 mm}\nactive_region:\n  mode: front\n"
              "  inactive_beyond: 0.02 mm\n  freeze_behind: 0.02 mm");
  d = errors_of(replace(t, "length: 4 mm", "length: 40 mm"));
  INFO(all(d));
  REQUIRE(d.size() == 1);
  CHECK_THAT(d[0].str(), Catch::Contains("is less than the grid spacing"));
}

TEST_CASE("a pre-crack longer than the plate is a deck error", "[deck][errors][strict]") {
  auto d = errors_of(std::string(kGood) + "precracks:\n  - {start: [0 mm, 0 mm], length: 5 mm}\n");
  INFO(all(d));
  REQUIRE(d.size() == 1);
  CHECK_THAT(d[0].str(), Catch::StartsWith("deck.yaml:14:35: precracks[0].length: the pre-crack ends at [5 mm, 0 mm], "
                                           "outside the plate (x in [0, 4] mm, y in [-1, 1] mm)"));
  d = errors_of(std::string(kGood) + "precracks:\n  - {start: [0 mm, 1.5 mm], length: 1 mm}\n");
  REQUIRE(d.size() == 1);
  CHECK_THAT(d[0].str(), Catch::Contains("precracks[0].start: the pre-crack starts at [0 mm, 1.5 mm], outside"));
  // On the plate, from the left edge: fine.
  CHECK(errors_of(std::string(kGood) + "precracks:\n  - {start: [0 mm, 0 mm], length: 1 mm, angle: 45}\n").empty());
}

TEST_CASE("a thermal field below 0 K at the first or last step is a deck error", "[deck][errors][strict]") {
  // A steep ramp: 300 K - 1e5 K/m * 4 mm = -100 K at the right end.
  const std::string t = replace(kGood, "  type: test_constant\n  value: 30 degC",
                                "  type: ramp\n  T_a: 300 K\n  gradient: -1e5");
  auto d = check_errors_of(t);
  INFO(all(d));
  REQUIRE(d.size() == 1);
  CHECK_THAT(d[0].str(), Catch::StartsWith("deck.yaml:7:9: thermal: the ramp field gives T = -"));
  CHECK_THAT(d[0].str(), Catch::Contains("a temperature must be above 0 K"));
  // A moving ramp that goes below 0 K only at the last front position.
  std::string moving = replace(kGood, "  type: test_constant\n  value: 30 degC",
                               "  type: ramp\n  T_a: 300 K\n  gradient: 1e5\n  frame: front");
  moving = replace(moving, "run:\n  steps: 2", "cold_front: {start: 0 mm, increment: 2 mm}\nrun:\n  steps: 2");
  d = check_errors_of(moving);
  INFO(all(d));
  REQUIRE(d.size() == 1);
  CHECK_THAT(d[0].str(), Catch::Contains("at step 2"));
  // A gentle ramp is fine.
  CHECK(check_errors_of(replace(kGood, "  type: test_constant\n  value: 30 degC",
                                "  type: ramp\n  T_a: 300 K\n  gradient: -1e3"))
            .empty());
}

TEST_CASE("quantities far outside any material warn about a forgotten unit", "[deck][warnings][strict]") {
  auto w = warnings_of(std::string(kGood) + "material:\n  youngs_modulus: 72\n");
  CHECK(has(w, "implausible value: material.youngs_modulus = 72 Pa is below 1e+06 Pa"));
  CHECK(has(w, "was a unit forgotten?"));
  CHECK(has(w, "'72 GPa'"));
  CHECK_FALSE(has(warnings_of(std::string(kGood) + "material:\n  youngs_modulus: 72 GPa\n"), "implausible"));
  // 20 as a temperature is 20 K: degC was meant.
  w = warnings_of(replace(kGood, "value: 30 degC", "value: 20"));
  CHECK(has(w, "implausible value: thermal.value = 20 K is below 100 K"));
  CHECK(has(w, "write '20 degC'"));
  w = warnings_of(std::string(kGood) + "material:\n  fracture_energy: {G0: 3.8e6}\n");
  CHECK(has(w, "material.fracture_energy.G0 = 3.8e+06 J/m^2 is above 1e+06 J/m^2"));
  CHECK_FALSE(has(warnings_of(kGood), "implausible"));
}

TEST_CASE("a second YAML document is an error, not ignored", "[deck][errors][strict]") {
  auto d = errors_of(std::string(kGood) + "---\nrun:\n  steps: 5\n");
  INFO(all(d));
  REQUIRE(d.size() == 1);
  CHECK_THAT(d[0].str(), Catch::StartsWith("deck.yaml:14:1: a second YAML document (after '---')"));
  // A leading '---' and a trailing empty document are one document.
  CHECK(errors_of(std::string("---\n") + kGood).empty());
  CHECK(errors_of(std::string(kGood) + "---\n").empty());
}

TEST_CASE("deck size is bounded and special files are refused", "[deck][errors][strict]") {
  Registry reg = make_registry();
  auto err = [&](const std::string& path) -> std::string {
    try {
      load_deck(path, {}, reg);
    } catch (const InputError& e) {
      return all(e.items());
    }
    return "(accepted)";
  };
  CHECK_THAT(err("/dev/zero"), Catch::Contains("/dev/zero: is not a regular file"));
  const fs::path dir = fs::temp_directory_path() / ("peritherm-strict-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path big = dir / "big.yaml";
  {
    std::ofstream f(big);
    f << kGood << "description: |\n";
    const std::string line = "  " + std::string(100, 'x') + "\n";
    for (std::size_t n = 0; n < kMaxDeckBytes / line.size() + 10; ++n) f << line;
  }
  CHECK_THAT(err(big.string()), Catch::Contains("more than the 4 MiB a deck may have"));
  CHECK_THAT(err(dir.string()), Catch::Contains("is a directory"));
  fs::remove_all(dir);
  // The same bound for a deck given as text.
  std::string text = std::string(kGood) + "description: \"" + std::string(kMaxDeckBytes, 'y') + "\"\n";
  try {
    load_deck_string(text, "deck.yaml", ".", {}, reg);
    FAIL("a deck over the limit must be refused");
  } catch (const InputError& e) {
    CHECK_THAT(all(e.items()), Catch::Contains("more than the 4 MiB"));
  }
}

TEST_CASE("node counts that overflow an integer are reported as sizes", "[deck][errors][strict]") {
  auto d = errors_of(replace(replace(kGood, "length: 4 mm", "length: 1e9"), "width: 2 mm", "width: 1e9"));
  INFO(all(d));
  REQUIRE(d.size() == 1);
  CHECK_THAT(d[0].str(), Catch::Contains("e+25 nodes (7500000000000 x 7500000000000)"));
  CHECK_THAT(d[0].str(), Catch::Contains("more than domain.max_nodes"));
  CHECK(d[0].str().find("-9223372036854775808") == std::string::npos);
  // Within max_nodes but more columns than an int holds.
  d = errors_of(replace(replace(replace(kGood, "length: 4 mm", "length: 3.5e5"), "width: 2 mm", "width: 0.4 mm"),
                        "  m: 3", "  m: 3\n  max_nodes: 10000000000"));
  INFO(all(d));
  REQUIRE(d.size() == 1);
  CHECK_THAT(d[0].str(), Catch::Contains("more than 2147483647 along one side"));
}

TEST_CASE("override errors: an index overflow is a bad path, values are placed at the override argument",
          "[deck][errors][strict]") {
  const std::string t = std::string(kGood) + "failure:\n  - type: critical_stretch\n";
  auto d = errors_of(t, {"failure.99999999999999999999.d_min=1"});
  INFO(all(d));
  REQUIRE(d.size() == 1);
  CHECK(d[0].str() ==
        "--set failure.99999999999999999999.d_min=1: failure.99999999999999999999.d_min: index 99999999999999999999 "
        "is not a valid list index (the list has 1 entries)");
  d = errors_of(t, {"failure.3.d_min=1"});
  REQUIRE(d.size() == 1);
  CHECK_THAT(d[0].str(), Catch::Contains("index 3 is past the end of the list"));
  // A bad value: the position is the --set argument, not deck.yaml:1:1.
  d = errors_of(t, {"domain.horizon=0.4 parsec"});
  REQUIRE(d.size() == 1);
  CHECK(d[0].str() == "--set domain.horizon=0.4 parsec: domain.horizon: unknown unit 'parsec' for a length "
                      "(known: m, cm, mm, um)");
  d = errors_of(t, {"failure.0.d_minn=0.5"});
  REQUIRE(d.size() == 1);
  CHECK_THAT(d[0].str(), Catch::StartsWith("--set failure.0.d_minn=0.5: failure[0].d_minn: unknown key 'd_minn'"));
  // A whole new section from --set.
  d = errors_of(kGood, {"execution.threads=many"});
  REQUIRE(d.size() == 1);
  CHECK(d[0].str() == "--set execution.threads=many: execution.threads: expected an integer, got 'many'");
  // Deck errors keep their deck positions.
  d = errors_of(replace(kGood, "m: 3", "m: 1"), {"run.steps=3"});
  REQUIRE(d.size() == 1);
  CHECK(d[0].str() == "deck.yaml:5:6: domain.m: value 1 is out of range [2, 24]");
}

TEST_CASE("aliases of the wrong type and merge keys are reported with a position", "[deck][errors][strict]") {
  // An alias to a list where a section is expected.
  auto d = errors_of(std::string("sizes: &s [1, 2]\n") + replace(kGood, "run:\n  steps: 2", "run: *s"));
  INFO(all(d));
  REQUIRE_FALSE(d.empty());
  for (const auto& x : d) CHECK(x.mark.line > 0);
  // An alias to a map without 'type' for a plugin section (and the same
  // written out): yaml-cpp's "invalid node; ..." without a position before.
  d = errors_of(std::string("defaults: &m {value: 300 K}\n") +
                replace(kGood, "thermal:\n  type: test_constant\n  value: 30 degC", "thermal: *m"));
  INFO(all(d));
  CHECK_THAT(all(d), Catch::Contains("deck.yaml:1:11: thermal.type: missing required key 'type'"));
  for (const auto& x : d) CHECK(x.mark.line > 0);
  d = errors_of(replace(kGood, "  type: test_constant\n", ""));
  REQUIRE(d.size() == 1);
  CHECK(d[0].str().rfind("deck.yaml:7:3: thermal.type: missing required key 'type'", 0) == 0);
  // A merge key (yaml-cpp reads '<<' as a plain key).
  d = errors_of(std::string("base: &b {steps: 3}\n") + replace(kGood, "run:\n  steps: 2", "run:\n  <<: *b"));
  INFO(all(d));
  REQUIRE_FALSE(d.empty());
  for (const auto& x : d) CHECK(x.mark.line > 0);
  CHECK_THAT(all(d), Catch::Contains("merge keys"));
}

TEST_CASE("sweep grid values are validated before any case runs", "[deck][errors][strict][sweep]") {
  const fs::path dir = fs::temp_directory_path() / ("peritherm-grid-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path deck = dir / "deck.yaml";
  std::ofstream(deck) << replace(kGood, "active_region:\n  mode: all",
                                 "cold_front: {start: -1 mm, increment: 0.1 mm}\nactive_region:\n  mode: front\n"
                                 "  inactive_beyond: 2 mm");
  Registry reg = make_registry();
  // Good values pass.
  validate_sweep_grid(deck.string(), {}, {"thermal.value=300,310", "run.steps=1,2"}, reg);
  try {
    validate_sweep_grid(deck.string(), {}, {"thermal.value=300,hot,-5", "run.steps=2,40", "thermal.valu=1"}, reg);
    FAIL("bad grid values must be refused");
  } catch (const InputError& e) {
    const std::string s = all(e.items());
    INFO(s);
    CHECK_THAT(s, Catch::Contains("--grid thermal.value=300,hot,-5: thermal.value: value 'hot': "));
    CHECK_THAT(s, Catch::Contains("--grid thermal.value=300,hot,-5: thermal.value: value '-5': value -5"));
    // run.steps=40 moves the front past the plate: a cross-section check, at its deck position.
    CHECK_THAT(s, Catch::Contains("cold_front.start: with --grid value run.steps=40: the inactive region would vanish"));
    CHECK_THAT(s, Catch::Contains("--grid thermal.valu=1: thermal.valu: value '1': unknown key 'valu'"));
    CHECK(e.items().size() == 4);
  }
  fs::remove_all(dir);
}
