#include "input/deck.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "core/error.hpp"
#include "io/output.hpp"
#include "run/material.hpp"

namespace peritherm {

namespace fs = std::filesystem;

Schema domain_schema() {
  Schema s("domain", "the plate: a rectangle x in [x0, x0 + length], y in [-width/2, width/2], "
                     "uniform grid dx = horizon / m");
  s.add_required_real("length", Dimension::Length, "plate length L along x (Table 1: 30 mm)").positive();
  s.add_required_real("width", Dimension::Length, "plate width w along y (Table 1: 4-18 mm)").positive();
  s.add_required_real("horizon", Dimension::Length, "peridynamic horizon delta (Table 1: 0.4 or 0.2 mm)").positive();
  s.add_int("m", 6, "horizon over grid spacing, m = delta / dx (Table 1: 6)").range(2, 24);
  s.add_real("x0", 0.0, Dimension::Length, "x of the plate's left (cold, notched) edge");
  s.add_int("max_nodes", 20000000, "refuse grids larger than this (guards against unit slips)").range(1, 1e10);
  return s;
}

Schema cold_front_schema() {
  Schema s("cold_front", "the water-gap interface in plate coordinates; it advances a fixed "
                         "increment per step (paper: 0.015 mm x 1600 steps)");
  s.add_real("start", 0.0, Dimension::Length, "front position at step 0");
  s.add_real("increment", 1.5e-5, Dimension::Length, "front advance per step (Table 1: 0.015 mm)").range(0, std::nullopt);
  s.add_optional_real("speed", Dimension::Velocity, "immersion speed v (selects tabulated profiles; time = advance / v)").positive();
  return s;
}

Schema active_region_schema() {
  Schema s("active_region", "which nodes the solver moves; the rest are inactive (held at u = 0)");
  s.add_choice("mode", "front", {"all", "front"},
               "all nodes active, or inactive beyond front + inactive_beyond (Fig. 1)");
  s.add_real("inactive_beyond", 0.010, Dimension::Length,
             "nodes with x > front + this are inactive (gap h 5 mm + 5 mm into the oven)").positive();
  s.add_real("release_step", 0.0, Dimension::Length,
             "mode front: free the oven's nodes in bands of this width (the inactive region starts at front + "
             "inactive_beyond moved up to the next multiple of release_step), so that the free nodes change "
             "every release_step / cold_front.increment steps instead of every grid column; 0: the paper's "
             "rule, a column as the front passes. An approximation: the active region is up to release_step "
             "longer; its measured effect is in docs/performance.md")
      .range(0, std::nullopt);
  s.add_real("freeze_behind", 0.0, Dimension::Length,
             "hold nodes with x < front - this at their current displacement (far behind the front, "
             "in the bath); 0: off. An approximation: its measured effect is in docs/performance.md")
      .range(0, std::nullopt);
  s.add_choice("freeze_release", "verify", {"verify", "none"},
               "with freeze_behind > 0: verify = after the solve on the unfrozen part, release the frozen "
               "nodes and continue the same solver on the whole active plate (it stops at once when the "
               "whole plate already meets the solver's tolerance), so every step ends in the same "
               "equilibrium test as without freezing; none = keep them held (cheaper, spurious cracks at "
               "the freeze line: docs/performance.md)");
  return s;
}

double inactive_limit(const Deck& d, double front) {
  const double ib = d.active_region.real("inactive_beyond"), step = d.active_region.real("release_step");
  if (!(step > 0)) return front + ib;
  const double start = d.cold_front.real("start");
  // bands from the first limit; 1e-9 of a band absorbs the rounding of start + k * increment
  const double bands = std::max(0.0, std::ceil((front - start) / step - 1e-9));
  return start + ib + bands * step;
}

RegionColumns region_columns(const Deck& d, int nx, double x0, double dx, double front) {
  const bool front_mode = d.active_region.string("mode") == "front";
  const double xlim = inactive_limit(d, front), fb = d.active_region.real("freeze_behind");
  RegionColumns c{nx, 0};
  if (front_mode)
    for (int i = 0; i < nx; ++i)
      if (x0 + (i + 0.5) * dx > xlim) {
        c.i_lim = i;
        break;
      }
  if (fb > 0)
    while (c.i_frz < c.i_lim && x0 + (c.i_frz + 0.5) * dx < front - fb) ++c.i_frz;
  return c;
}

Schema run_schema() {
  Schema s("run", "the step cycle (Fig. 2)");
  s.add_int("steps", 1600, "number of front advances (Sect. 3: 1600)").range(0, 1e8);
  s.add_int("output_every", 50, "write fields every N steps (0: only the last)").range(0, 1e8);
  s.add_int("checkpoint_every", 0, "write a checkpoint every N steps (0: off)").range(0, 1e8);
  s.add_real("checkpoint_minutes", 10.0, Dimension::None, "also checkpoint every this many minutes of wall time (0: off)").range(0, std::nullopt);
  s.add_bool("resolve", false, "re-solve and re-check until no bond breaks in a step (Sect. 3; paper: off)");
  s.add_int("max_rounds", 20, "cap on re-solve rounds per step").range(1, 100000);
  s.add_choice("warm_start", "previous", {"previous", "previous_plus_thermal", "extrapolate"},
               "initial guess of each step: previous solution (paper), or plus the step's change of the "
               "thermal-expansion guess, or extrapolate = the previous solution plus its last change, 2 u_n - "
               "u_(n-1) (from step 2 on; nodes fixed now keep theirs)");
  s.add_real("progress_seconds", 10.0, Dimension::None, "interval of progress lines when not on a terminal").positive();
  return s;
}

Schema output_schema() {
  Schema s("output", "results: one HDF5 file (+ XDMF sidecar) and a summary YAML");
  s.add_string("directory", "", "output directory (default: out/<deck name>; -o overrides)");
  s.add_strings("fields", {"displacement", "temperature", "damage", "velocity"},
                "nodal fields written at output steps");
  s.add_bool("bonds", false, "also write the bond-state bits at output steps");
  return s;
}

Schema execution_schema() {
  Schema s("execution", "where and how the mechanics runs");
  s.add_choice("backend", "cpu", {"cpu", "cuda"}, "cpu (reference, OpenMP) or cuda");
  s.add_choice("precision", "fp64", {"fp64", "fp32"}, "floating point of the force kernel (fp32: cuda only)");
  s.add_int("threads", 0, "OpenMP threads (0: OMP_NUM_THREADS or all cores)").range(0, 4096);
  s.add_choice("failure_rounds", "auto", {"auto", "host"},
               "where the failure criteria, the damage and the velocity are computed on the cuda backend: "
               "auto (on the device when every criterion has a device implementation, else on the host) or "
               "host (always on the host: the reference path)");
  return s;
}

Schema precrack_schema() {
  Schema s("precrack", "a straight pre-crack: bonds crossing the segment start broken");
  s.add_required_reals("start", Dimension::Length, "start point [x, y] (e.g. on the left edge [0, 0])").size(2);
  s.add_required_real("length", Dimension::Length, "segment length (paper: 1 mm)").positive();
  s.add_real("angle", 0.0, Dimension::Angle, "angle to the +x axis (paper: 45 or 0)");
  return s;
}

std::vector<std::pair<std::string, Schema>> kernel_sections() {
  return {{"domain", domain_schema()},       {"material", material_schema()},
          {"cold_front", cold_front_schema()}, {"active_region", active_region_schema()},
          {"run", run_schema()},             {"output", output_schema()},
          {"execution", execution_schema()}};
}

static SourceMark mark_of(const YAML::Node& n, const std::string& file) { return source_mark(n, file); }

// --set a.b.c=value (numeric components index lists). Every node the override
// puts into the tree reports the --set argument as its position.
static void apply_override(YAML::Node& root, const std::string& spec, Diagnostics& diag) {
  const auto eq = spec.find('=');
  const SourceMark cli{"--set " + spec, -1, -1};
  if (eq == std::string::npos || eq == 0) {
    diag.add(cli, spec, "expected --set key.path=value");
    return;
  }
  std::string keypath = spec.substr(0, eq), value = spec.substr(eq + 1);
  std::vector<std::string> parts;
  std::stringstream ss(keypath);
  for (std::string p; std::getline(ss, p, '.');) parts.push_back(p);
  if (parts.empty() || keypath.back() == '.' ||
      std::any_of(parts.begin(), parts.end(), [](const std::string& p) { return p.empty(); })) {
    diag.add(cli, keypath, "empty component in the key path (expected a.b.c=value)");
    return;
  }
  YAML::Node val;
  try {
    std::vector<YAML::Node> docs = YAML::LoadAll(value);
    if (docs.size() > 1) {
      diag.add(cli, keypath, "the value holds more than one YAML document");
      return;
    }
    val = docs.empty() ? YAML::Node(YAML::NodeType::Null) : docs[0];
  } catch (const YAML::Exception&) {
    val = YAML::Node(value);
  }
  OverrideOrigins::add(val, cli);
  // A numeric path component indexes a list: 1 = index (in *idx), 0 = a map
  // key, -1 = past the end or not a representable index (reported).
  auto list_index = [&](const YAML::Node& node, const std::string& p, std::size_t* idx) {
    const bool numeric = !p.empty() && std::all_of(p.begin(), p.end(), ::isdigit);
    if (!numeric || !node.IsSequence()) return 0;
    const auto r = std::from_chars(p.data(), p.data() + p.size(), *idx);
    if (r.ec != std::errc() || r.ptr != p.data() + p.size()) {
      diag.add(cli, keypath, "index " + p + " is not a valid list index (the list has " +
                                 std::to_string(node.size()) + " entries)");
      return -1;
    }
    if (*idx < node.size()) return 1;
    diag.add(cli, keypath, "index " + p + " is past the end of the list (it has " + std::to_string(node.size()) +
                               " entries)");
    return -1;
  };
  // The key node of `key` in map `m` (created by operator[]) reports the override too.
  auto mark_key = [&](const YAML::Node& m, const std::string& key) {
    for (auto it = m.begin(); it != m.end(); ++it)
      if (it->first.IsScalar() && it->first.Scalar() == key) OverrideOrigins::add(it->first, cli);
  };
  YAML::Node cur = root;
  for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
    const std::string& p = parts[i];
    std::size_t idx = 0;
    const int li = list_index(cur, p, &idx);
    if (li < 0) return;
    if (li == 1) {
      cur.reset(cur[idx]);
      continue;
    }
    if (cur.IsDefined() && !cur.IsNull() && !cur.IsMap()) {
      diag.add(cli, keypath, "'" + p + "' is not inside a section");
      return;
    }
    if (!cur[p].IsDefined() || cur[p].IsNull()) {
      YAML::Node fresh(YAML::NodeType::Map);
      OverrideOrigins::add(fresh, cli);
      cur[p] = fresh;
      mark_key(cur, p);
    }
    cur.reset(cur[p]);
  }
  const std::string& p = parts.back();
  std::size_t idx = 0;
  const int li = list_index(cur, p, &idx);
  if (li < 0) return;
  if (li == 1) {
    cur[idx] = val;
  } else if (cur.IsMap() || cur.IsNull() || !cur.IsDefined()) {
    cur[p] = val;
    mark_key(cur, p);
  } else {
    diag.add(cli, keypath, "'" + keypath.substr(0, keypath.rfind('.')) + "' is a value, not a section");
  }
}

static PluginSection plugin_section(PluginKind kind, const YAML::Node& node, const std::string& path,
                                    const std::string& file, const std::string& default_type,
                                    Registry& reg, Diagnostics& diag) {
  PluginSection ps;
  ps.kind = kind;
  const SourceMark m = mark_of(node, file);
  std::string type = default_type;
  // The type's node, when written. (Assigning a missing key's node to a
  // YAML::Node throws yaml-cpp's InvalidNode: a section without 'type' used to
  // end as "invalid node; ..." without a position.)
  YAML::Node tnode;
  bool has_type = false;
  if (node.IsDefined() && !node.IsNull()) {
    if (!node.IsMap()) {
      diag.add(m, path, std::string("expected a map with a 'type' key naming a ") + kind_name(kind));
      return ps;
    }
    if (node["type"].IsDefined()) {
      tnode.reset(node["type"]);
      has_type = true;
      if (!tnode.IsScalar()) {
        diag.add(mark_of(tnode, file), path + ".type", "expected a plugin type name");
        return ps;
      }
      type = tnode.Scalar();
    }
  }
  if (type.empty()) {
    diag.add(m, path + ".type", std::string("missing required key 'type' (a ") + kind_name(kind) +
                                    "; one of: " + [&] {
                                      std::string s;
                                      for (auto& n : reg.names(kind)) s += (s.empty() ? "" : ", ") + n;
                                      return s;
                                    }() + ")");
    return ps;
  }
  ps.type = type;
  ps.entry = reg.find(kind, type);
  if (!ps.entry) {
    std::string known;
    for (auto& n : reg.names(kind)) known += (known.empty() ? "" : ", ") + n;
    std::string msg = std::string("unknown ") + kind_name(kind) + " type '" + type + "' (known: " + known + ")";
    std::string dym = did_you_mean(type, reg.names(kind));
    if (!dym.empty()) msg += "; did you mean '" + dym + "'?";
    diag.add(has_type ? mark_of(tnode, file) : m, path + ".type", msg);
    return ps;
  }
  std::vector<std::string> extra{"type"};
  // `coupling` belongs to fields that compute T (pd_heat): a field that prescribes T
  // cannot follow the cracks, so say that instead of "unknown key".
  if (kind == PluginKind::Thermal && node.IsMap() && node["coupling"].IsDefined() &&
      !ps.entry->schema.find("coupling")) {
    const YAML::Node c = node["coupling"];
    const std::string val = c.IsScalar() ? c.Scalar() : std::string("?");
    diag.add(mark_of(c, file), path + ".coupling",
             "the " + type + " field prescribes the temperature (T does not depend on the cracks), so it has no "
             "'coupling' key" + (val == "two_way" ? std::string(" and cannot be coupled two-way") : std::string()) +
             ": two-way coupling (a broken bond conducts no heat) needs a computed field, "
             "'thermal: {type: pd_heat, coupling: two_way}'; a prescribed field is one-way by construction "
             "(remove the key)");
    extra.push_back("coupling");
  }
  ps.params = ps.entry->schema.validate(node, path, file, diag, extra);
  ps.params.set_first("type", type, has_type ? mark_of(tnode, file) : m, has_type);
  return ps;
}

static std::vector<PluginSection> plugin_list(PluginKind kind, const YAML::Node& node,
                                              const std::string& path, const std::string& file,
                                              Registry& reg, Diagnostics& diag) {
  std::vector<PluginSection> out;
  if (!node.IsDefined() || node.IsNull()) return out;
  if (!node.IsSequence()) {
    diag.add(mark_of(node, file), path,
             std::string("expected a list of ") + kind_name(kind) + " entries (each '- type: ...')");
    return out;
  }
  for (std::size_t i = 0; i < node.size(); ++i)
    out.push_back(plugin_section(kind, node[i], path + "[" + std::to_string(i) + "]", file, "", reg, diag));
  return out;
}

// Values far outside any material this model is meant for: most often a
// forgotten unit (a plain number is SI: "youngs_modulus: 72" is 72 Pa). A
// warning, not an error: the deck may mean it.
static std::string g3(double v) {
  std::ostringstream os;
  os.precision(3);
  os << v;
  return os.str();
}

static std::string g6(double v) {
  std::ostringstream os;
  os.precision(6);
  os << v;
  return os.str();
}

static void temperature_warnings(const Schema& s, const Params& p, std::vector<std::string>& w) {
  for (const auto& spec : s.params()) {
    if (spec.type == ParamType::Section && spec.sub && p.has(spec.name)) {
      temperature_warnings(*spec.sub, p.section(spec.name), w);
      continue;
    }
    if (spec.type != ParamType::Real || spec.dim != Dimension::Temperature || !p.given(spec.name)) continue;
    const double T = p.real(spec.name);
    if (T < 100.0)
      w.push_back("implausible value: " + p.path(spec.name) + " = " + g3(T) +
                  " K is below 100 K; a plain number is read in kelvin: for degrees Celsius write '" + g3(T) +
                  " degC' (was a unit forgotten?)");
  }
}

static void plausibility_warnings(const Deck& d, std::vector<std::string>& w) {
  struct Range {
    const char* key;
    double lo, hi;
    const char* unit;
    const char* typical;
  };
  static const Range material[] = {
      {"youngs_modulus", 1e6, 2e12, "Pa", "soda-lime glass: 72 GPa; write e.g. '72 GPa'"},
      {"density", 10, 3e4, "kg/m^3", "glass: 2440 kg/m^3"},
      {"conductivity", 1e-3, 1e4, "W/(m K)", "glass: 1 W/(m K)"},
      {"heat_capacity", 10, 1e5, "J/(kg K)", "glass: 840 J/(kg K)"},
  };
  static const Range fracture[] = {
      {"G0", 1e-2, 1e6, "J/m^2", "glass: 3.8 J/m^2"},
      {"G0_max", 1e-2, 1e6, "J/m^2", "glass: 3.8 J/m^2"},
      {"G0_min", 1e-2, 1e6, "J/m^2", "glass: 1.6 J/m^2"},
  };
  auto check = [&](const Params& p, const Range& r) {
    if (!p.given(r.key)) return;
    const double v = p.real(r.key);
    if (v >= r.lo && v <= r.hi) return;
    const bool low = v < r.lo;
    w.push_back("implausible value: " + p.path(r.key) + " = " + g3(v) + " " + r.unit + " is " +
                (low ? "below " : "above ") + g3(low ? r.lo : r.hi) + " " + r.unit +
                ", far outside any material this model is meant for (" + r.typical +
                "); a plain number is read in " + r.unit + ": was a unit forgotten?");
  };
  for (const auto& r : material) check(d.material, r);
  if (d.material.has("fracture_energy"))
    for (const auto& r : fracture) check(d.material.section("fracture_energy"), r);
  temperature_warnings(material_schema(), d.material, w);
  for (const PluginSection* ps : {&d.thermal, &d.mechanics, &d.solver})
    if (ps->entry) temperature_warnings(ps->entry->schema, ps->params, w);
  for (const auto* list : {&d.failure, &d.analysis})
    for (const auto& ps : *list)
      if (ps.entry) temperature_warnings(ps.entry->schema, ps.params, w);
}

static Deck load_tree(YAML::Node root, const std::string& file, const std::string& dir,
                      const std::string& name, const std::vector<std::string>& overrides, Registry& reg) {
  Diagnostics diag;
  if (!root.IsDefined() || root.IsNull()) {
    throw InputError(SourceMark{file, 1, 1}, "", "the deck is empty");
  }
  if (!root.IsMap()) {
    throw InputError(mark_of(root, file), "", "the deck must be a map of sections (domain:, thermal:, ...)");
  }
  OverrideOrigins origins;  // --set values report the --set argument as their position
  for (const auto& o : overrides) apply_override(root, o, diag);
  diag.raise_if_any();

  Deck d;
  d.file = file;
  d.dir = dir;
  d.name = name;

  // Known top-level keys; duplicates and misspellings.
  std::vector<std::string> known = {"plugins", "thermal", "mechanics", "solver", "failure",
                                    "analysis", "precracks", "description"};
  for (auto& [n, s] : kernel_sections()) known.push_back(n);
  std::map<std::string, int> seen;
  for (auto it = root.begin(); it != root.end(); ++it) {
    if (!it->first.IsScalar()) {
      diag.add(mark_of(it->first, file), "", "a section name must be a plain word");
      continue;
    }
    const std::string key = it->first.Scalar();
    if (seen.count(key)) {
      diag.add(mark_of(it->first, file), key,
               "duplicate section (first given at line " + std::to_string(seen[key]) + ")");
      continue;
    }
    seen[key] = mark_of(it->first, file).line;
    if (key == "<<") {
      diag.add(mark_of(it->first, file), key,
               "YAML merge keys ('<<: *anchor') are not supported by the deck reader: write the sections out");
      continue;
    }
    if (std::find(known.begin(), known.end(), key) == known.end()) {
      std::string msg = "unknown section '" + key + "'";
      std::string dym = did_you_mean(key, known);
      if (!dym.empty()) msg += "; did you mean '" + dym + "'?";
      diag.add(mark_of(it->first, file), key, msg);
    }
  }

  // Shared-library plugins first: they add types the rest may name.
  if (YAML::Node pl = root["plugins"]; pl.IsDefined() && !pl.IsNull()) {
    if (!pl.IsSequence()) {
      diag.add(mark_of(pl, file), "plugins", "expected a list of shared-library paths");
    } else {
      for (std::size_t i = 0; i < pl.size(); ++i) {
        if (!pl[i].IsScalar()) {
          diag.add(mark_of(pl[i], file), "plugins[" + std::to_string(i) + "]", "expected a path");
          continue;
        }
        std::string p = pl[i].Scalar();
        if (!p.empty() && p[0] != '/' && !dir.empty()) {
          fs::path cand = fs::path(dir) / p;
          if (fs::exists(cand)) p = cand.string();
        }
        try {
          reg.load_library(p, mark_of(pl[i], file));
          // The resolved deck names the library by its absolute path, so that
          // it loads again from wherever the resolved deck is read.
          std::error_code ec;
          fs::path abs = fs::absolute(p, ec);
          d.plugin_libs.push_back(ec ? p : abs.lexically_normal().string());
        } catch (const InputError& e) {
          for (const auto& it : e.items()) diag.add(it.mark, it.path, it.message);
        }
      }
    }
  }

  auto sec = [&](const std::string& key, const Schema& s) { return s.validate(root[key], key, file, diag); };
  d.domain = sec("domain", domain_schema());
  d.material = sec("material", material_schema());
  d.cold_front = sec("cold_front", cold_front_schema());
  d.active_region = sec("active_region", active_region_schema());
  d.run = sec("run", run_schema());
  d.output = sec("output", output_schema());
  d.execution = sec("execution", execution_schema());
  if (YAML::Node pc = root["precracks"]; pc.IsDefined() && !pc.IsNull()) {
    if (!pc.IsSequence()) {
      diag.add(mark_of(pc, file), "precracks", "expected a list of pre-cracks (each '- start: [x, y]')");
    } else {
      const Schema s = precrack_schema();
      for (std::size_t i = 0; i < pc.size(); ++i)
        d.precracks.push_back(s.validate(pc[i], "precracks[" + std::to_string(i) + "]", file, diag));
    }
  }
  if (!root["thermal"].IsDefined() || root["thermal"].IsNull())
    diag.add(SourceMark{file, 1, 1}, "thermal",
             "missing required section 'thermal' (a thermal field: type analytical, tabulated, uniform, ...)");
  else
    d.thermal = plugin_section(PluginKind::Thermal, root["thermal"], "thermal", file, "", reg, diag);
  d.mechanics = plugin_section(PluginKind::Mechanics, root["mechanics"], "mechanics", file,
                               reg.find(PluginKind::Mechanics, "pmb") ? "pmb" : "", reg, diag);
  d.solver = plugin_section(PluginKind::Solver, root["solver"], "solver", file,
                            reg.find(PluginKind::Solver, "ncg") ? "ncg" : "", reg, diag);
  d.failure = plugin_list(PluginKind::Failure, root["failure"], "failure", file, reg, diag);
  d.analysis = plugin_list(PluginKind::Analysis, root["analysis"], "analysis", file, reg, diag);
  diag.raise_if_any();

  // Output field names: the same list the writer accepts, at each entry's position.
  if (YAML::Node on = root["output"]; on.IsMap() && on["fields"].IsSequence()) {
    const auto& known = OutputWriter::known_fields();
    const YAML::Node fl = on["fields"];
    std::vector<std::string> seen_fields;
    for (std::size_t i = 0; i < fl.size(); ++i) {
      if (!fl[i].IsScalar()) continue;  // reported by the schema
      const std::string f = fl[i].Scalar();
      const std::string path = "output.fields[" + std::to_string(i) + "]";
      if (std::find(known.begin(), known.end(), f) == known.end()) {
        std::string k;
        for (const auto& n : known) k += (k.empty() ? "" : ", ") + n;
        std::string msg = "unknown output field '" + f + "' (known: " + k + ")";
        const std::string dym = did_you_mean(f, known);
        if (!dym.empty()) msg += "; did you mean '" + dym + "'?";
        diag.add(mark_of(fl[i], file), path, msg);
      } else if (std::find(seen_fields.begin(), seen_fields.end(), f) != seen_fields.end()) {
        diag.add(mark_of(fl[i], file), path, "output field '" + f + "' is listed twice");
      }
      seen_fields.push_back(f);
    }
  }

  // Cross-section checks that need several sections.
  const double h = d.domain.real("horizon");
  const int m = static_cast<int>(d.domain.integer("m"));
  const double dx = h / m;
  const double length = d.domain.real("length"), width0 = d.domain.real("width");
  const double cols = std::round(length / dx), rows = std::round(width0 / dx);
  const double nodes = cols * rows;
  // Sizes in floating point: a plate of 1e9 m overflows any integer node count.
  auto count_str = [](double v) {
    if (std::isfinite(v) && v < 1e15) return std::to_string(static_cast<long long>(v));
    std::ostringstream os;
    os.precision(3);
    os << v;
    return os.str();
  };
  constexpr double kMaxCells = 2147483647.0;  // nx and ny are ints
  bool grid_ok = true;
  if (!(nodes <= static_cast<double>(d.domain.integer("max_nodes")))) {
    diag.add(d.domain.mark("horizon"), "domain.horizon",
             "the grid would have " + count_str(nodes) + " nodes (" + count_str(cols) + " x " + count_str(rows) +
                 "), more than domain.max_nodes = " + std::to_string(d.domain.integer("max_nodes")) +
                 " (check the units of length, width and horizon)");
    grid_ok = false;
  } else if (cols > kMaxCells || rows > kMaxCells) {
    diag.add(d.domain.mark("horizon"), "domain.horizon",
             "the grid would have " + count_str(cols) + " x " + count_str(rows) +
                 " nodes: more than 2147483647 along one side (check the units of length, width and horizon)");
    grid_ok = false;
  }
  if (nodes < 1 || d.domain.real("width") < dx || d.domain.real("length") < dx) {
    diag.add(d.domain.mark("horizon"), "domain.horizon", "the plate is smaller than one grid spacing");
    grid_ok = false;
  }
  const double x0 = d.domain.real("x0"), plate_end = x0 + length, half_w = 0.5 * width0;
  if (d.active_region.string("mode") == "front") {
    const double f_end = d.cold_front.real("start") +
                         d.cold_front.real("increment") * static_cast<double>(d.run.integer("steps"));
    const double x_end = inactive_limit(d, f_end);
    if (x_end >= plate_end - dx)
      diag.add(d.cold_front.mark("start"), "cold_front.start",
               "the inactive region would vanish before the last step: front end " + std::to_string(f_end) +
                   " m + inactive_beyond " + std::to_string(d.active_region.real("inactive_beyond")) + " m" +
                   (d.active_region.real("release_step") > 0
                        ? " (moved up to " + std::to_string(x_end) + " m by release_step)"
                        : std::string()) +
                   " reaches the plate end at " + std::to_string(plate_end) +
                   " m, leaving no fixed node (rigid-body modes); start the front further left, "
                   "shorten the run or lower active_region.inactive_beyond");
  }
  // Something to solve at the first and the last step: the node test of
  // Simulation::set_active_region (region_columns: inactive x > front +
  // inactive_beyond in mode front; frozen x < front - freeze_behind).
  if (grid_ok && cols <= 1e8) {
    const bool front_mode = d.active_region.string("mode") == "front";
    const double ib = d.active_region.real("inactive_beyond"), fb = d.active_region.real("freeze_behind");
    const int nx = static_cast<int>(cols);
    const long long steps = d.run.integer("steps");
    auto active_columns = [&](double front) {
      const RegionColumns c = region_columns(d, nx, x0, dx, front);
      return c.i_lim - c.i_frz;
    };
    const double f0 = d.cold_front.real("start"), f1 = f0 + d.cold_front.real("increment") * double(steps);
    const double first_x = x0 + 0.5 * dx, last_x = x0 + (nx - 0.5) * dx;
    bool reported = false;
    for (const auto& [step, f] : {std::pair<long long, double>{0, f0}, {steps, f1}}) {
      if (reported || active_columns(f) > 0) continue;
      reported = true;
      std::string why;
      const double xlim = inactive_limit(d, f);
      if (front_mode && first_x > xlim)
        why = "front + active_region.inactive_beyond = " + g6(xlim) +
              " m is left of the first node column (x = " + g6(first_x) +
              " m): the inactive region covers the whole plate";
      else if (fb > 0 && f - fb > last_x)
        why = "front - active_region.freeze_behind = " + g6(f - fb) +
              " m is right of the last node column (x = " + g6(last_x) +
              " m): the frozen region covers the whole plate";
      else
        why = "the frozen region (x < front - freeze_behind) and the inactive region (x > front + "
              "inactive_beyond) leave no node column between them";
      diag.add(d.cold_front.mark("start"), "cold_front.start",
               "nothing to solve at step " + std::to_string(step) + " (front at " + g6(f) +
                   " m): " + why + "; move cold_front.start or change active_region");
    }
    if (!reported && fb > 0 && front_mode && fb + ib < dx)
      diag.add(d.active_region.mark("freeze_behind"), "active_region.freeze_behind",
               "freeze_behind + inactive_beyond = " + g6(fb + ib) + " m is less than the grid spacing " +
                   g6(dx) + " m: at some steps no node column lies between the frozen and the "
                   "inactive region (nothing to solve)");
  }
  // Pre-cracks must lie on the plate: a notch longer than the plate would be
  // clipped silently.
  for (std::size_t i = 0; i < d.precracks.size(); ++i) {
    const Params& pc = d.precracks[i];
    const auto& st = pc.reals("start");
    if (st.size() != 2) continue;
    const double a = pc.real("angle") * M_PI / 180.0, len = pc.real("length");
    const double ex = st[0] + len * std::cos(a), ey = st[1] + len * std::sin(a);
    const double tol = 1e-9 * std::max(length, width0);
    auto inside = [&](double x, double y) {
      return x >= x0 - tol && x <= plate_end + tol && y >= -half_w - tol && y <= half_w + tol;
    };
    auto pt = [](double x, double y) {
      std::ostringstream os;
      os.precision(6);
      os << "[" << x * 1e3 << " mm, " << y * 1e3 << " mm]";
      return os.str();
    };
    std::ostringstream plate;
    plate.precision(6);
    plate << "x in [" << x0 * 1e3 << ", " << plate_end * 1e3 << "] mm, y in [" << -half_w * 1e3 << ", "
          << half_w * 1e3 << "] mm";
    if (!inside(st[0], st[1]))
      diag.add(pc.mark("start"), pc.path("start"),
               "the pre-crack starts at " + pt(st[0], st[1]) + ", outside the plate (" + plate.str() + ")");
    else if (!inside(ex, ey))
      diag.add(pc.mark("length"), pc.path("length"),
               "the pre-crack ends at " + pt(ex, ey) + ", outside the plate (" + plate.str() +
                   "): it is longer than the plate allows (it would be clipped at the edge)");
  }
  if (d.execution.string("precision") == "fp32" && d.execution.string("backend") != "cuda")
    diag.add(d.execution.mark("precision"), "execution.precision", "fp32 is offered by the cuda backend only");
  diag.raise_if_any();
  if (d.failure.empty()) d.warnings.push_back("no failure criterion: bonds never break");
  if (d.active_region.real("freeze_behind") > 0 && d.active_region.string("freeze_release") == "none")
    d.warnings.push_back("active_region.freeze_behind > 0 freezes the plate behind the front: on the quick quench deck "
                         "it created spurious transverse cracks at the freeze line (docs/performance.md, "
                         "'Model only what a scene needs') with freeze_release: none; use it for cost studies, not for crack "
                         "paths (freeze_release: verify ends every step in the whole-plate equilibrium test)");
  if (d.cold_front.real("increment") > dx)
    d.warnings.push_back("cold_front.increment exceeds the grid spacing dx = " + std::to_string(dx) +
                         " m: the paper keeps the advance well below dx (0.015 mm vs 0.067 mm)");

  plausibility_warnings(d, d.warnings);

  // "Model only what the scene needs" (issue 9; docs/hard_cases.md, docs/performance.md):
  // resolution or physics that the scene can be judged to need more or less of.
  auto mm = [](double v) {
    std::ostringstream os;
    os.precision(3);
    os << v * 1e3 << " mm";
    return os.str();
  };
  const double width = d.domain.real("width");
  // Paper Sect. 4.3: delta = 0.2 mm is chosen so that w/delta >= 20 for every plate.
  if (width / h < 20.0)
    d.warnings.push_back("domain: w/delta = " + std::to_string(width / h).substr(0, 5) +
                         " is below 20 (paper Sect. 4.3 chooses delta so that w/delta >= 20; Appendix A3 shows "
                         "that a coarser horizon changes the crack type near a transition)");
  // Paper Sect. 4.3 (m-ratio): m = 4 was used for fatigue, m = 6 here because a larger m
  // gives less grid dependence of the crack path; the cost grows as m^2.
  if (m < 4)
    d.warnings.push_back("domain.m = " + std::to_string(m) +
                         " is below 4: the crack path depends on the grid (paper Sect. 4.3 uses m = 6; m = 4 "
                         "is the smallest it cites)");
  else if (m > 8)
    d.warnings.push_back("domain.m = " + std::to_string(m) +
                         " is more than the scene needs: the paper uses m = 6 and the cost grows as m^2 "
                         "(bonds per node) times the node count");
  // Sect. 4.3 reason (b), Appendix A3: the horizon must be small relative to the width over
  // which the temperature changes; for Eq. A1 that width is L_D. The paper's Fig. 5 decks
  // use delta = 0.4 mm with L_D = 1 mm (delta = 0.4 L_D) and still see the horizon change
  // the answer near a transition (Appendix A3), so delta > L_D / 2 is flagged.
  if (d.thermal.type == "analytical" && d.thermal.params.has("L_D")) {
    const double LD = d.thermal.params.real("L_D");
    if (h > 0.5 * LD)
      d.warnings.push_back("domain.horizon " + mm(h) + " is larger than L_D/2 = " + mm(0.5 * LD) +
                           " of the analytical field: the horizon smears the temperature gradient over which "
                           "the crack is driven (paper Sect. 4.3 (b), Appendix A3); use delta <= L_D/2");
    else if (h < 0.1 * LD)
      d.warnings.push_back("domain.horizon " + mm(h) + " is below L_D/10 = " + mm(0.1 * LD) +
                           ": finer than the scene needs (the delta-convergence of Appendix A3 stops changing "
                           "at delta = 0.2 mm for a thermal length of about 1 mm and goes no finer than 0.1 mm); "
                           "the cost grows as 1/delta^4 (nodes x iterations)");
    // Eq. A1 varies over x_front +- H; nodes fixed inside that band cannot take their
    // thermal strain (paper: H = 2h = 10 mm, inactive beyond h + 5 mm = 10 mm = H).
    if (d.active_region.string("mode") == "front" && d.thermal.params.has("H") &&
        d.active_region.real("inactive_beyond") < d.thermal.params.real("H"))
      d.warnings.push_back("active_region.inactive_beyond " + mm(d.active_region.real("inactive_beyond")) +
                           " is shorter than the analytical field's transition H = " +
                           mm(d.thermal.params.real("H")) +
                           ": nodes whose temperature still changes are held at u = 0 (paper: H = 10 mm, "
                           "inactive beyond 10 mm)");
  }
  // An active region that includes the whole plate solves for nodes deep in the oven where
  // nothing changes, and leaves no node fixed (rigid-body modes).
  if (d.active_region.string("mode") == "all" && d.cold_front.real("increment") > 0)
    d.warnings.push_back("active_region.mode: all solves for the whole plate, also where nothing changes (paper: "
                         "inactive beyond 5 mm into the oven), and fixes no node: the plate has rigid-body "
                         "modes; measured effect in docs/performance.md");
  return d;
}

static std::string size_str(std::uintmax_t bytes) {
  std::ostringstream os;
  os.precision(3);
  if (bytes >= (1u << 20)) os << double(bytes) / double(1u << 20) << " MiB";
  else os << bytes << " bytes";
  return os.str();
}

Deck load_deck_string(const std::string& text, const std::string& name, const std::string& dir,
                      const std::vector<std::string>& overrides, Registry& reg) {
  if (text.size() > kMaxDeckBytes)
    throw InputError(SourceMark{name, -1, -1}, "",
                     "the deck is " + size_str(text.size()) + ", more than the " + size_str(kMaxDeckBytes) +
                         " a deck may have (data belongs in files the deck names)");
  YAML::Node root;
  try {
    std::vector<YAML::Node> docs = YAML::LoadAll(text);
    if (!docs.empty()) root = docs[0];
    // A deck is one YAML document: a second one after '---' would be ignored.
    for (std::size_t i = 1; i < docs.size(); ++i) {
      if (!docs[i].IsDefined() || docs[i].IsNull()) continue;
      throw InputError(mark_of(docs[i], name), "",
                       "a second YAML document (after '---'): a deck is one document and the rest would be "
                       "ignored; remove the '---' line or put the second deck in its own file");
    }
  } catch (const YAML::ParserException& e) {
    throw InputError(SourceMark{name, e.mark.line + 1, e.mark.column + 1}, "", "YAML syntax error: " + e.msg);
  } catch (const YAML::Exception& e) {
    throw InputError(SourceMark{name, -1, -1}, "", std::string("YAML error: ") + e.what());
  }
  try {
    return load_tree(root, name, dir, fs::path(name).stem().string(), overrides, reg);
  } catch (const YAML::Exception& e) {
    SourceMark m{name, -1, -1};
    if (!e.mark.is_null()) m.line = e.mark.line + 1, m.column = e.mark.column + 1;
    throw InputError(m, "", std::string("YAML error: ") + e.msg);
  }
}

Deck load_deck(const std::string& path, const std::vector<std::string>& overrides, Registry& reg) {
  // Only regular files, and only so much of them: /dev/zero, a FIFO or a
  // multi-megabyte file must not be read into memory whole.
  std::error_code ec;
  const auto st = fs::status(path, ec);
  if (ec || !fs::exists(st)) throw InputError(SourceMark{path, -1, -1}, "", "cannot open deck file");
  if (fs::is_directory(st)) throw InputError(SourceMark{path, -1, -1}, "", "is a directory, not a deck file");
  if (!fs::is_regular_file(st))
    throw InputError(SourceMark{path, -1, -1}, "",
                     "is not a regular file (a device, FIFO or socket); a deck is a YAML file");
  const auto size = fs::file_size(path, ec);
  if (!ec && size > kMaxDeckBytes)
    throw InputError(SourceMark{path, -1, -1}, "",
                     "the deck is " + size_str(size) + ", more than the " + size_str(kMaxDeckBytes) +
                         " a deck may have (data belongs in files the deck names)");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(SourceMark{path, -1, -1}, "", "cannot open deck file");
  std::string text(kMaxDeckBytes + 1, '\0');
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  text.resize(static_cast<std::size_t>(in.gcount()));  // more than the limit: reported by load_deck_string
  std::string dir = fs::path(path).parent_path().string();
  return load_deck_string(text, path, dir.empty() ? "." : dir, overrides, reg);
}

std::vector<std::string> load_deck_plugins(const std::string& path, Registry& reg) {
  std::ifstream in(path, std::ios::binary);
  std::error_code ec;
  if (!in || !fs::is_regular_file(path, ec)) throw InputError(SourceMark{path, -1, -1}, "", "cannot open deck file");
  std::string text(kMaxDeckBytes + 1, '\0');
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  text.resize(static_cast<std::size_t>(in.gcount()));
  if (text.size() > kMaxDeckBytes)
    throw InputError(SourceMark{path, -1, -1}, "", "the deck is larger than " + size_str(kMaxDeckBytes));
  std::string dir = fs::path(path).parent_path().string();
  if (dir.empty()) dir = ".";
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::ParserException& e) {
    throw InputError(SourceMark{path, e.mark.line + 1, e.mark.column + 1}, "", "YAML syntax error: " + e.msg);
  }
  std::vector<std::string> out;
  if (!root.IsMap() || !root["plugins"].IsSequence()) return out;
  Diagnostics diag;
  for (const auto& item : root["plugins"]) {
    if (!item.IsScalar()) continue;
    std::string p = item.Scalar();
    if (!p.empty() && p[0] != '/' && fs::exists(fs::path(dir) / p)) p = (fs::path(dir) / p).string();
    try {
      reg.load_library(p, mark_of(item, path));
      out.push_back(p);
    } catch (const InputError& e) {
      for (const auto& it : e.items()) diag.add(it.mark, it.path, it.message);
    }
  }
  diag.raise_if_any();
  return out;
}

std::pair<std::string, std::vector<std::string>> parse_grid_spec(const std::string& spec) {
  const SourceMark m{"--grid " + spec, -1, -1};
  const auto eq = spec.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == spec.size())
    throw InputError(m, "", "expected --grid key.path=v1,v2,...");
  std::pair<std::string, std::vector<std::string>> out{spec.substr(0, eq), {}};
  std::stringstream ss(spec.substr(eq + 1));
  for (std::string v; std::getline(ss, v, ',');)
    if (!v.empty()) out.second.push_back(v);
  if (out.second.empty()) throw InputError(m, out.first, "no values");
  return out;
}

void validate_sweep_grid(const std::string& deck_path, const std::vector<std::string>& sets,
                         const std::vector<std::string>& grid_specs, const Registry& base) {
  // The deck with the sweep's own --set options must load: else every case fails.
  {
    Registry reg = base;
    load_deck(deck_path, sets, reg);
  }
  Diagnostics diag;
  for (const auto& spec : grid_specs) {
    std::pair<std::string, std::vector<std::string>> axis;
    try {
      axis = parse_grid_spec(spec);
    } catch (const InputError& e) {
      for (const auto& it : e.items()) diag.add(it.mark, it.path, it.message);
      continue;
    }
    const SourceMark at{"--grid " + spec, -1, -1};
    for (const auto& v : axis.second) {
      std::vector<std::string> o = sets;
      const std::string set = axis.first + "=" + v;
      o.push_back(set);
      Registry reg = base;
      try {
        load_deck(deck_path, o, reg);
      } catch (const InputError& e) {
        for (const auto& it : e.items()) {
          if (it.mark.file == "--set " + set)  // the value itself: place it at the --grid argument
            diag.add(at, it.path, "value '" + v + "': " + it.message);
          else  // a check the value fails elsewhere in the deck (e.g. the run no longer fits the plate)
            diag.add(it.mark, it.path, "with --grid value " + set + ": " + it.message);
        }
      }
    }
  }
  diag.raise_if_any();
}

std::string Deck::resolved_yaml() const {
  YAML::Emitter out;
  out << YAML::BeginMap;
  if (!plugin_libs.empty()) {
    out << YAML::Key << "plugins" << YAML::Value << YAML::BeginSeq;
    for (auto& p : plugin_libs) out << p;
    out << YAML::EndSeq;
  }
  auto sec = [&](const char* k, const Params& p) {
    out << YAML::Key << k << YAML::Value;
    p.emit(out);
  };
  sec("domain", domain);
  sec("material", material);
  sec("cold_front", cold_front);
  sec("active_region", active_region);
  out << YAML::Key << "precracks" << YAML::Value << YAML::BeginSeq;
  for (auto& p : precracks) p.emit(out);
  out << YAML::EndSeq;
  sec("thermal", thermal.params);
  sec("mechanics", mechanics.params);
  sec("solver", solver.params);
  out << YAML::Key << "failure" << YAML::Value << YAML::BeginSeq;
  for (auto& p : failure) p.params.emit(out);
  out << YAML::EndSeq;
  out << YAML::Key << "analysis" << YAML::Value << YAML::BeginSeq;
  for (auto& p : analysis) p.params.emit(out);
  out << YAML::EndSeq;
  sec("run", run);
  sec("output", output);
  sec("execution", execution);
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

namespace {
void flatten_yaml(const YAML::Node& n, const std::string& prefix, std::map<std::string, std::string>& out) {
  if (n.IsMap()) {
    for (const auto& kv : n) flatten_yaml(kv.second, prefix.empty() ? kv.first.as<std::string>() : prefix + "." + kv.first.as<std::string>(), out);
  } else if (n.IsSequence()) {
    if (n.size() == 0) out[prefix] = "[]";
    for (std::size_t i = 0; i < n.size(); ++i) flatten_yaml(n[i], prefix + "." + std::to_string(i), out);
  } else if (n.IsNull()) {
    out[prefix] = "null";
  } else {
    out[prefix] = n.as<std::string>();
  }
}
}  // namespace

std::vector<std::string> resolved_deck_differences(const std::string& a, const std::string& b) {
  std::map<std::string, std::string> fa, fb;
  flatten_yaml(YAML::Load(a), "", fa);
  flatten_yaml(YAML::Load(b), "", fb);
  std::vector<std::string> d;
  auto ia = fa.begin();
  auto ib = fb.begin();
  while (ia != fa.end() || ib != fb.end()) {
    if (ib == fb.end() || (ia != fa.end() && ia->first < ib->first)) {
      d.push_back(ia->first + ": " + ia->second + " -> (absent)");
      ++ia;
    } else if (ia == fa.end() || ib->first < ia->first) {
      d.push_back(ib->first + ": (absent) -> " + ib->second);
      ++ib;
    } else {
      if (ia->second != ib->second) d.push_back(ia->first + ": " + ia->second + " -> " + ib->second);
      ++ia, ++ib;
    }
  }
  return d;
}

}  // namespace peritherm
