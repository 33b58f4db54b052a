#pragma once
// Input decks: YAML, validated against the kernel's section schemas and the
// registered plugins' schemas. Every problem is reported together, each with
// file:line:column and the key path; nothing runs on a bad deck.
#include <string>
#include <vector>

#include "core/registry.hpp"
#include "core/schema.hpp"

namespace peritherm {

struct PluginSection {
  PluginKind kind;
  std::string type;
  const Registry::Entry* entry = nullptr;
  Params params;
};

struct Deck {
  std::string file;  // as given
  std::string dir;   // directory of the file (for relative paths)
  std::string name;  // file stem
  std::vector<std::string> plugin_libs;
  Params domain, material, cold_front, active_region, run, output, execution;
  std::vector<Params> precracks;
  PluginSection thermal, mechanics, solver;
  std::vector<PluginSection> failure, analysis;
  std::vector<std::string> warnings;

  // The fully resolved deck (every default filled in, SI values) as YAML.
  std::string resolved_yaml() const;
};

// Kernel section schemas (also shown by `describe`).
Schema domain_schema();
Schema cold_front_schema();
Schema active_region_schema();
Schema run_schema();
Schema output_schema();
Schema execution_schema();
Schema precrack_schema();
std::vector<std::pair<std::string, Schema>> kernel_sections();

// Parse and validate. `overrides` are "a.b.c=value" strings (from --set),
// applied to the YAML tree before validation. Shared-library plugins named in
// the deck are loaded into `reg`. Throws InputError with every diagnostic.
Deck load_deck(const std::string& path, const std::vector<std::string>& overrides, Registry& reg);
Deck load_deck_string(const std::string& text, const std::string& name, const std::string& dir,
                      const std::vector<std::string>& overrides, Registry& reg);

}  // namespace peritherm
