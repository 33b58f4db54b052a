#pragma once
// Helpers of the deck error tests (tests/errors/): a small valid deck, a
// registry with the test plugins, the diagnostics a deck text produces.
#include <catch2/catch.hpp>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "input/deck.hpp"
#include "run/builtin.hpp"
#include "support/test_plugins.hpp"

namespace peritherm::deck_test {

inline const char* const kGood = R"(domain:
  length: 4 mm
  width: 2 mm
  horizon: 0.4 mm
  m: 3
thermal:
  type: test_constant
  value: 30 degC
active_region:
  mode: all
run:
  steps: 2
)";

inline Registry make_registry() {
  Registry reg;
  register_builtin_plugins(reg);
  testing::register_test_plugins(reg);
  return reg;
}

// Every diagnostic of loading `text` (empty: the deck loads).
inline std::vector<Diagnostic> errors_of(const std::string& text, std::vector<std::string> sets = {}) {
  Registry reg = make_registry();
  try {
    load_deck_string(text, "deck.yaml", ".", sets, reg);
  } catch (const InputError& e) {
    return e.items();
  }
  return {};
}

// Does some diagnostic's text contain `needle`?
inline bool has(const std::vector<Diagnostic>& d, const std::string& needle) {
  for (const auto& x : d)
    if (x.str().find(needle) != std::string::npos) return true;
  return false;
}

// `s` with the first `from` replaced by `to` (which must be there).
inline std::string replace(std::string s, const std::string& from, const std::string& to) {
  auto p = s.find(from);
  REQUIRE(p != std::string::npos);
  return s.replace(p, from.size(), to);
}

}  // namespace peritherm::deck_test
