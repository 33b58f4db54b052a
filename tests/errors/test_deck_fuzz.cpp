// Fuzz-style robustness test: mutate the shipped decks (deleted, duplicated
// and retyped keys, wrong types, re-indented lines, random bytes) and check
// that every variant ends in a valid setup or a clean input error (exit 2 in
// the CLI) — never a crash, a hang, another exception or a half-built state.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "core/error.hpp"
#include "input/deck.hpp"
#include "run/builtin.hpp"
#include "run/simulation.hpp"

using namespace peritherm;
namespace fs = std::filesystem;

namespace {

std::vector<std::pair<std::string, std::string>> example_decks() {
  std::vector<std::pair<std::string, std::string>> decks;
  for (const char* sub : {"inputs/quick", "inputs/verification"}) {
    const fs::path dir = fs::path(PERITHERM_SOURCE_DIR) / sub;
    if (!fs::exists(dir)) continue;
    for (const auto& e : fs::directory_iterator(dir)) {
      if (e.path().extension() != ".yaml") continue;
      std::ifstream in(e.path());
      std::stringstream ss;
      ss << in.rdbuf();
      decks.emplace_back(e.path().string(), ss.str());
    }
  }
  std::sort(decks.begin(), decks.end());
  return decks;
}

std::vector<std::string> lines_of(const std::string& s) {
  std::vector<std::string> v;
  std::stringstream ss(s);
  for (std::string l; std::getline(ss, l);) v.push_back(l);
  return v;
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& l : v) s += l + "\n";
  return s;
}

std::string mutate(const std::string& text, std::mt19937_64& rng, int kind) {
  auto lines = lines_of(text);
  if (lines.empty()) return text;
  std::uniform_int_distribution<std::size_t> pick(0, lines.size() - 1);
  static const char* values[] = {"", "abc", "-1", "0", "1e308", "-1e308", "nan", ".inf", "[1, 2]", "{a: 1}",
                                 "true", "~", "1e-300 mm", "3 parsec", "[", "\"", "-", "0x10", "12 mm/s", "[]"};
  switch (kind) {
    case 0: lines.erase(lines.begin() + static_cast<long>(pick(rng))); break;  // delete a key
    case 1: {  // duplicate a key
      auto i = pick(rng);
      lines.insert(lines.begin() + static_cast<long>(i), lines[i]);
      break;
    }
    case 2: {  // retype a value
      auto i = pick(rng);
      auto c = lines[i].find(':');
      if (c != std::string::npos)
        lines[i] = lines[i].substr(0, c + 1) + " " + values[rng() % (sizeof values / sizeof *values)];
      break;
    }
    case 3: {  // re-indent
      auto i = pick(rng);
      if (rng() % 2) lines[i] = "  " + lines[i];
      else if (lines[i].rfind("  ", 0) == 0) lines[i] = lines[i].substr(2);
      break;
    }
    case 4: {  // random bytes
      std::string s = join(lines);
      const int n = 1 + static_cast<int>(rng() % 4);
      for (int k = 0; k < n && !s.empty(); ++k) s[rng() % s.size()] = static_cast<char>(rng() % 256);
      return s;
    }
    case 5: {  // rename a key (misspelling)
      auto i = pick(rng);
      auto c = lines[i].find(':');
      if (c != std::string::npos && c > 0) {
        std::size_t p = rng() % c;
        if (lines[i][p] != ' ' && lines[i][p] != '-') lines[i][p] = static_cast<char>('a' + rng() % 26);
      }
      break;
    }
  }
  return join(lines);
}

}  // namespace

TEST_CASE("1000+ mutated decks end in a valid setup or a clean input error", "[deck][fuzz]") {
  const auto decks = example_decks();
  REQUIRE(!decks.empty());
  Log quiet(Log::Quiet);
  std::mt19937_64 rng(20261213);
  const int variants = 1200;
  int valid = 0, input_errors = 0;
  // Keep every variant cheap to set up: a mutation may not turn a small deck
  // into a huge grid. --set overrides are applied after parsing, so they win.
  const std::vector<std::string> guard = {"domain.max_nodes=60000"};
  for (int v = 0; v < variants; ++v) {
    const auto& [path, text] = decks[static_cast<std::size_t>(v) % decks.size()];
    const std::string mutated = mutate(text, rng, static_cast<int>(rng() % 6));
    Registry reg;
    register_builtin_plugins(reg);
    try {
      Deck d = load_deck_string(mutated, path, fs::path(path).parent_path().string(), guard, reg);
      Simulation sim(std::move(d), reg, quiet);  // plugin constructors run their checks
      ++valid;
    } catch (const InputError& e) {
      ++input_errors;
      REQUIRE(!e.items().empty());
      for (const auto& it : e.items()) REQUIRE(!it.message.empty());
    } catch (const std::exception& e) {
      FAIL_CHECK("variant " << v << " of " << path << " threw a non-input error: " << e.what() << "\n--- deck ---\n"
                            << mutated);
    }
  }
  INFO("valid " << valid << ", input errors " << input_errors);
  CHECK(valid + input_errors == variants);
  CHECK(valid > 0);         // the mutations are not all fatal
  CHECK(input_errors > 0);  // and not all harmless
}
