#pragma once
// Input decks: YAML, validated against the kernel's section schemas and the
// registered plugins' schemas. Every problem is reported together, each with
// file:line:column and the key path; nothing runs on a bad deck.
#include <cstddef>
#include <string>
#include <utility>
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

// Where the inactive region starts at a front position (active_region.mode front, Fig. 1): nodes with
// x > this are held at u = 0. It is front + inactive_beyond, the paper's rule; with
// active_region.release_step > 0 that limit is moved up to the next multiple of release_step from the
// run's first limit (cold_front.start + inactive_beyond), so that the oven's nodes are freed a band of
// release_step at a time instead of one grid column every few steps (each change of the free nodes
// costs linear_pcg a full assembly of K). Never less than the paper's limit, at most release_step more.
// The one rule for Simulation::set_active_region and the deck's checks.
double inactive_limit(const Deck& d, double front);

// The active region by node columns at a front, node column i at x = x0 + (i + 0.5) dx (Grid::x):
// inactive (held at u = 0; mode front only) are the columns i >= i_lim (x > inactive_limit; nx: none),
// frozen (x < front - freeze_behind, freeze_behind > 0) the columns i < i_frz, i_frz <= i_lim, so the
// active columns are i_lim - i_frz. The one node test of Simulation::set_active_region and the deck's
// "something to solve" check.
struct RegionColumns {
  int i_lim, i_frz;
};
RegionColumns region_columns(const Deck& d, int nx, double x0, double dx, double front);

// Kernel section schemas (also shown by `describe`).
Schema domain_schema();
Schema cold_front_schema();
Schema active_region_schema();
Schema run_schema();
Schema output_schema();
Schema execution_schema();
Schema precrack_schema();
std::vector<std::pair<std::string, Schema>> kernel_sections();

// The largest deck read (bytes); a larger one, or a file that is not a
// regular file (/dev/zero, a FIFO), is refused before it is read.
inline constexpr std::size_t kMaxDeckBytes = std::size_t(4) << 20;

// Parse and validate. `overrides` are "a.b.c=value" strings (from --set),
// applied to the YAML tree before validation. Shared-library plugins named in
// the deck are loaded into `reg`. Throws InputError with every diagnostic.
Deck load_deck(const std::string& path, const std::vector<std::string>& overrides, Registry& reg);
Deck load_deck_string(const std::string& text, const std::string& name, const std::string& dir,
                      const std::vector<std::string>& overrides, Registry& reg);

// Loads only the shared-library plugins a deck's `plugins:` list names (for
// `describe --deck`); returns their paths. The rest of the deck is not checked.
std::vector<std::string> load_deck_plugins(const std::string& path, Registry& reg);

// The leaves in which two resolved decks differ, as "key.path: a -> b" in key order
// (sequence items by index, "failure.1.type"; "(absent)" for a key only one has).
// For --resume: which settings a checkpoint's deck and this run's deck disagree on.
std::vector<std::string> resolved_deck_differences(const std::string& a, const std::string& b);

// A sweep's `--grid key.path=v1,v2,...` argument: the key path and its values.
// Throws InputError (at "--grid SPEC") when it is not of that form.
std::pair<std::string, std::vector<std::string>> parse_grid_spec(const std::string& spec);

// Validates every value of every grid spec before a sweep starts a case: the
// deck is loaded with `sets` and `--set key=value` for each value alone, as
// `peritherm run` of that case would load it (schema, units, ranges and the
// cross-section checks). Throws one InputError with every problem: a bad value
// is placed at "--grid SPEC" with its key path ("value 'abc': ..."); a check
// the value makes fail elsewhere keeps that position. `base` is copied for each
// load (it should hold the built-in plugins; the deck's libraries load into the
// copies). Plugin constructors are not run (a `check` of one case does that).
void validate_sweep_grid(const std::string& deck_path, const std::vector<std::string>& sets,
                         const std::vector<std::string>& grid_specs, const Registry& base);

}  // namespace peritherm
