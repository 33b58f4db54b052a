#pragma once
// Parameter schemas: the single source for validation, defaults, units,
// error messages and the generated parameter reference (`describe`).
//
// A plugin class declares its schema once:
//
//   Schema s("critical_stretch", "Eq. 9: break a bond when s - alpha T >= s0(T)");
//   s.add_real("d_min", 0.3, Dimension::None, "damage threshold (Eq. 16a)").range(0, 1);
//   s.add_required_real("length", Dimension::Length, "plate length");
//   s.add_choice("reset", "never", {"never", "every"}, "beta reset policy");
//
// and reads the validated values from a Params object.
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "core/error.hpp"
#include "core/units.hpp"

namespace YAML {
class Node;
class Emitter;
}

namespace peritherm {

enum class ParamType { Bool, Int, Real, String, Choice, RealList, StringList, Section, SectionList };
const char* param_type_name(ParamType t);

using Value = std::variant<bool, long long, double, std::string, std::vector<double>,
                           std::vector<std::string>>;

class Schema;

struct ParamSpec {
  std::string name;
  ParamType type = ParamType::Real;
  Dimension dim = Dimension::None;
  bool required = false;
  std::optional<Value> def;  // default (when not required and not optional)
  bool optional = false;     // may be absent, with no default
  std::optional<double> lo, hi;  // allowed range (inclusive unless *_open)
  bool lo_open = false, hi_open = false;
  std::vector<std::string> choices;  // for Choice
  int list_size = -1;                // fixed list length, -1 = any
  std::string doc;
  std::shared_ptr<Schema> sub;  // for Section / SectionList

  ParamSpec& range(std::optional<double> lo_, std::optional<double> hi_, bool lo_open_ = false,
                   bool hi_open_ = false);
  ParamSpec& positive() { return range(0.0, std::nullopt, true, false); }
  ParamSpec& size(int n) {
    list_size = n;
    return *this;
  }
  std::string range_str() const;    // "(0, 1]" or "" when unrestricted
  std::string default_str() const;  // "required", "optional", or the value
};

class Params;

class Schema {
 public:
  Schema() = default;
  Schema(std::string name, std::string description);

  const std::string& name() const { return name_; }
  const std::string& description() const { return description_; }
  const std::vector<ParamSpec>& params() const { return params_; }
  const ParamSpec* find(const std::string& key) const;

  ParamSpec& add_real(const std::string& n, double def, Dimension d, const std::string& doc);
  ParamSpec& add_required_real(const std::string& n, Dimension d, const std::string& doc);
  ParamSpec& add_optional_real(const std::string& n, Dimension d, const std::string& doc);
  ParamSpec& add_int(const std::string& n, long long def, const std::string& doc);
  ParamSpec& add_required_int(const std::string& n, const std::string& doc);
  ParamSpec& add_bool(const std::string& n, bool def, const std::string& doc);
  ParamSpec& add_string(const std::string& n, const std::string& def, const std::string& doc);
  ParamSpec& add_required_string(const std::string& n, const std::string& doc);
  ParamSpec& add_optional_string(const std::string& n, const std::string& doc);
  ParamSpec& add_choice(const std::string& n, const std::string& def,
                        std::vector<std::string> choices, const std::string& doc);
  ParamSpec& add_reals(const std::string& n, std::vector<double> def, Dimension d,
                       const std::string& doc);
  ParamSpec& add_required_reals(const std::string& n, Dimension d, const std::string& doc);
  ParamSpec& add_strings(const std::string& n, std::vector<std::string> def,
                         const std::string& doc);
  // A nested map validated by `sub`; absent means all of sub's defaults.
  ParamSpec& add_section(const std::string& n, Schema sub, const std::string& doc);
  // A list of maps, each validated by `sub`; absent means an empty list.
  ParamSpec& add_section_list(const std::string& n, Schema sub, const std::string& doc);

  // Validate `node` (a YAML map, or null for "all defaults") against the
  // schema. Every problem is added to `diag` with file:line:col and the key
  // path `prefix.key`; valid parts are still returned.
  Params validate(const YAML::Node& node, const std::string& prefix, const std::string& file,
                  Diagnostics& diag, const std::vector<std::string>& extra_keys = {}) const;

  // Markdown parameter table (for docs and `describe`).
  std::string table(bool markdown) const;

 private:
  ParamSpec& add(ParamSpec p);
  std::string name_, description_;
  std::vector<ParamSpec> params_;
};

// Validated parameter values of one schema, with where each came from.
class Params {
 public:
  Params() = default;

  bool has(const std::string& key) const;  // present (given or defaulted)
  bool given(const std::string& key) const;  // written in the deck
  double real(const std::string& key) const;
  long long integer(const std::string& key) const;
  bool boolean(const std::string& key) const;
  const std::string& string(const std::string& key) const;
  const std::vector<double>& reals(const std::string& key) const;
  const std::vector<std::string>& strings(const std::string& key) const;
  const Params& section(const std::string& key) const;
  const std::vector<Params>& sections(const std::string& key) const;
  std::optional<double> optional_real(const std::string& key) const;

  SourceMark mark(const std::string& key) const;  // where the key was written (or the section)
  const std::string& path() const { return path_; }  // key path of this section
  std::string path(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }
  // Throws an InputError pointing at the key: for cross-parameter checks in
  // plugin constructors.
  [[noreturn]] void error(const std::string& key, const std::string& message) const;

  // Emit as YAML (every default filled in, SI values).
  void emit(YAML::Emitter& out) const;
  const std::vector<std::string>& order() const { return order_; }

  // Builders (used by Schema::validate and by tests).
  void set(const std::string& key, Value v, SourceMark m = {}, bool given = true);
  // As set(), and moves the key to the front of the emit order (plugin "type").
  void set_first(const std::string& key, Value v, SourceMark m = {}, bool given = true);
  void set_section(const std::string& key, Params p, SourceMark m = {});
  void set_sections(const std::string& key, std::vector<Params> p, SourceMark m = {});
  void set_path(std::string p) { path_ = std::move(p); }
  void set_mark(SourceMark m) { self_ = std::move(m); }
  // The keys the schema declares: optional_real of any other key is a
  // ParameterError (the reader misspelt it), not "absent".
  void set_declared(std::vector<std::string> keys);
  const Value* value(const std::string& key) const;

 private:
  const Value& at(const std::string& key) const;
  std::string path_;
  SourceMark self_;
  std::vector<std::string> order_;
  std::map<std::string, Value> values_;
  std::map<std::string, Params> sections_;
  std::map<std::string, std::vector<Params>> lists_;
  std::map<std::string, SourceMark> marks_;
  std::map<std::string, bool> given_;
  std::shared_ptr<const std::vector<std::string>> declared_;
};

// Where a YAML node was written: file:line:column in the deck, or, for a node
// that an override (--set) put into the tree, that override (registered with
// OverrideOrigins while the deck is validated).
SourceMark source_mark(const YAML::Node& n, const std::string& file);

// While an object of this class lives (one per deck load), nodes added with
// add() -- an override's value and everything inside it -- report `origin`
// (e.g. "--set thermal.T_gap=abc") as their position instead of the line and
// column of the text they were parsed from.
class OverrideOrigins {
 public:
  OverrideOrigins();
  ~OverrideOrigins();
  OverrideOrigins(const OverrideOrigins&) = delete;
  OverrideOrigins& operator=(const OverrideOrigins&) = delete;
  static void add(const YAML::Node& n, const SourceMark& origin);

 private:
  void* saved_;
};

// Closest candidate by edit distance, for "did you mean" (empty if none close).
std::string did_you_mean(const std::string& key, const std::vector<std::string>& candidates);
std::string value_str(const Value& v);

}  // namespace peritherm
