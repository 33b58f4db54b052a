#include "core/schema.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <iomanip>
#include <set>
#include <sstream>

namespace peritherm {

const char* param_type_name(ParamType t) {
  switch (t) {
    case ParamType::Bool: return "bool";
    case ParamType::Int: return "int";
    case ParamType::Real: return "real";
    case ParamType::String: return "string";
    case ParamType::Choice: return "choice";
    case ParamType::RealList: return "list of real";
    case ParamType::StringList: return "list of string";
    case ParamType::Section: return "section";
    case ParamType::SectionList: return "list of sections";
  }
  return "?";
}

static std::string fmt_real(double v) {
  std::ostringstream os;
  os << std::setprecision(10) << v;
  return os.str();
}

std::string value_str(const Value& v) {
  struct V {
    std::string operator()(bool b) const { return b ? "true" : "false"; }
    std::string operator()(long long i) const { return std::to_string(i); }
    std::string operator()(double d) const { return fmt_real(d); }
    std::string operator()(const std::string& s) const { return s.empty() ? "\"\"" : s; }
    std::string operator()(const std::vector<double>& l) const {
      std::string s = "[";
      for (std::size_t i = 0; i < l.size(); ++i) s += (i ? ", " : "") + fmt_real(l[i]);
      return s + "]";
    }
    std::string operator()(const std::vector<std::string>& l) const {
      std::string s = "[";
      for (std::size_t i = 0; i < l.size(); ++i) s += (i ? ", " : "") + l[i];
      return s + "]";
    }
  };
  return std::visit(V{}, v);
}

ParamSpec& ParamSpec::range(std::optional<double> lo_, std::optional<double> hi_, bool lo_open_,
                            bool hi_open_) {
  lo = lo_;
  hi = hi_;
  lo_open = lo_open_;
  hi_open = hi_open_;
  return *this;
}

std::string ParamSpec::range_str() const {
  if (type == ParamType::Choice) {
    std::string s;
    for (const auto& c : choices) s += (s.empty() ? "" : " | ") + c;
    return s;
  }
  if (!lo && !hi) return "";
  std::string s = (lo && !lo_open) ? "[" : "(";
  s += lo ? fmt_real(*lo) : "-inf";
  s += ", ";
  s += hi ? fmt_real(*hi) : "inf";
  s += (hi && !hi_open) ? "]" : ")";
  return s;
}

std::string ParamSpec::default_str() const {
  if (required) return "required";
  if (type == ParamType::Section) return "(section)";
  if (type == ParamType::SectionList) return "[]";
  if (def) return value_str(*def);
  return "optional";
}

Schema::Schema(std::string name, std::string description)
    : name_(std::move(name)), description_(std::move(description)) {}

const ParamSpec* Schema::find(const std::string& key) const {
  for (const auto& p : params_)
    if (p.name == key) return &p;
  return nullptr;
}

ParamSpec& Schema::add(ParamSpec p) {
  PERITHERM_VERIFY(find(p.name) == nullptr, "duplicate parameter '" + p.name + "' in schema " + name_);
  params_.push_back(std::move(p));
  return params_.back();
}

ParamSpec& Schema::add_real(const std::string& n, double def, Dimension d, const std::string& doc) {
  ParamSpec p;
  p.name = n, p.type = ParamType::Real, p.dim = d, p.def = def, p.doc = doc;
  return add(std::move(p));
}
ParamSpec& Schema::add_required_real(const std::string& n, Dimension d, const std::string& doc) {
  ParamSpec p;
  p.name = n, p.type = ParamType::Real, p.dim = d, p.required = true, p.doc = doc;
  return add(std::move(p));
}
ParamSpec& Schema::add_optional_real(const std::string& n, Dimension d, const std::string& doc) {
  ParamSpec p;
  p.name = n, p.type = ParamType::Real, p.dim = d, p.optional = true, p.doc = doc;
  return add(std::move(p));
}
ParamSpec& Schema::add_int(const std::string& n, long long def, const std::string& doc) {
  ParamSpec p;
  p.name = n, p.type = ParamType::Int, p.def = def, p.doc = doc;
  return add(std::move(p));
}
ParamSpec& Schema::add_required_int(const std::string& n, const std::string& doc) {
  ParamSpec p;
  p.name = n, p.type = ParamType::Int, p.required = true, p.doc = doc;
  return add(std::move(p));
}
ParamSpec& Schema::add_bool(const std::string& n, bool def, const std::string& doc) {
  ParamSpec p;
  p.name = n, p.type = ParamType::Bool, p.def = def, p.doc = doc;
  return add(std::move(p));
}
ParamSpec& Schema::add_string(const std::string& n, const std::string& def, const std::string& doc) {
  ParamSpec p;
  p.name = n, p.type = ParamType::String, p.def = def, p.doc = doc;
  return add(std::move(p));
}
ParamSpec& Schema::add_required_string(const std::string& n, const std::string& doc) {
  ParamSpec p;
  p.name = n, p.type = ParamType::String, p.required = true, p.doc = doc;
  return add(std::move(p));
}
ParamSpec& Schema::add_optional_string(const std::string& n, const std::string& doc) {
  ParamSpec p;
  p.name = n, p.type = ParamType::String, p.optional = true, p.doc = doc;
  return add(std::move(p));
}
ParamSpec& Schema::add_choice(const std::string& n, const std::string& def,
                              std::vector<std::string> choices, const std::string& doc) {
  ParamSpec p;
  p.name = n, p.type = ParamType::Choice, p.def = def, p.choices = std::move(choices), p.doc = doc;
  return add(std::move(p));
}
ParamSpec& Schema::add_reals(const std::string& n, std::vector<double> def, Dimension d,
                             const std::string& doc) {
  ParamSpec p;
  p.name = n, p.type = ParamType::RealList, p.dim = d, p.def = std::move(def), p.doc = doc;
  return add(std::move(p));
}
ParamSpec& Schema::add_required_reals(const std::string& n, Dimension d, const std::string& doc) {
  ParamSpec p;
  p.name = n, p.type = ParamType::RealList, p.dim = d, p.required = true, p.doc = doc;
  return add(std::move(p));
}
ParamSpec& Schema::add_strings(const std::string& n, std::vector<std::string> def,
                               const std::string& doc) {
  ParamSpec p;
  p.name = n, p.type = ParamType::StringList, p.def = std::move(def), p.doc = doc;
  return add(std::move(p));
}
ParamSpec& Schema::add_section(const std::string& n, Schema sub, const std::string& doc) {
  ParamSpec p;
  p.name = n, p.type = ParamType::Section, p.sub = std::make_shared<Schema>(std::move(sub)), p.doc = doc;
  return add(std::move(p));
}
ParamSpec& Schema::add_section_list(const std::string& n, Schema sub, const std::string& doc) {
  ParamSpec p;
  p.name = n, p.type = ParamType::SectionList, p.sub = std::make_shared<Schema>(std::move(sub)),
  p.doc = doc;
  return add(std::move(p));
}

// ---------------------------------------------------------------------------
std::string did_you_mean(const std::string& key, const std::vector<std::string>& candidates) {
  auto dist = [](const std::string& a, const std::string& b) {
    std::vector<std::size_t> prev(b.size() + 1), cur(b.size() + 1);
    for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = j;
    for (std::size_t i = 1; i <= a.size(); ++i) {
      cur[0] = i;
      for (std::size_t j = 1; j <= b.size(); ++j) {
        std::size_t sub = prev[j - 1] + (std::tolower(a[i - 1]) == std::tolower(b[j - 1]) ? 0 : 1);
        cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, sub});
      }
      std::swap(prev, cur);
    }
    return prev[b.size()];
  };
  std::string best;
  std::size_t bestd = std::string::npos;
  for (const auto& c : candidates) {
    std::size_t d = dist(key, c);
    if (d < bestd) bestd = d, best = c;
  }
  std::size_t limit = std::max<std::size_t>(2, key.size() / 3);
  return (bestd <= limit) ? best : std::string();
}

namespace {
struct OriginTable {
  std::vector<std::pair<YAML::Node, SourceMark>> nodes;
};
thread_local OriginTable* g_origins = nullptr;
}  // namespace

OverrideOrigins::OverrideOrigins() : saved_(g_origins) { g_origins = new OriginTable; }
OverrideOrigins::~OverrideOrigins() {
  delete static_cast<OriginTable*>(g_origins);
  g_origins = static_cast<OriginTable*>(saved_);
}

void OverrideOrigins::add(const YAML::Node& n, const SourceMark& origin) {
  if (!g_origins || !n.IsDefined()) return;
  g_origins->nodes.emplace_back(n, origin);
  if (n.IsSequence()) {
    for (std::size_t i = 0; i < n.size(); ++i) add(n[i], origin);
  } else if (n.IsMap()) {
    for (auto it = n.begin(); it != n.end(); ++it) {
      add(it->first, origin);
      add(it->second, origin);
    }
  }
}

SourceMark source_mark(const YAML::Node& n, const std::string& file) {
  SourceMark m;
  m.file = file;
  if (!n.IsDefined()) return m;
  if (g_origins)
    for (const auto& [node, origin] : g_origins->nodes)
      if (node.is(n)) return origin;
  auto mk = n.Mark();
  if (mk.line >= 0) {
    m.line = mk.line + 1;
    m.column = mk.column + 1;
  }
  return m;
}

static SourceMark mark_of(const YAML::Node& n, const std::string& file) { return source_mark(n, file); }

static bool parse_int(const std::string& s, long long* out) {
  const char* b = s.data();
  const char* e = s.data() + s.size();
  while (b < e && std::isspace(static_cast<unsigned char>(*b))) ++b;
  while (e > b && std::isspace(static_cast<unsigned char>(e[-1]))) --e;
  if (b < e && *b == '+') ++b;
  auto r = std::from_chars(b, e, *out);
  return r.ec == std::errc() && r.ptr == e && b != e;
}

static bool parse_bool(const std::string& s, bool* out) {
  static const std::set<std::string> t = {"true", "True", "TRUE", "yes", "Yes", "on", "On"};
  static const std::set<std::string> f = {"false", "False", "FALSE", "no", "No", "off", "Off"};
  if (t.count(s)) return *out = true, true;
  if (f.count(s)) return *out = false, true;
  return false;
}

static bool in_range(const ParamSpec& p, double v) {
  if (p.lo && (p.lo_open ? !(v > *p.lo) : !(v >= *p.lo))) return false;
  if (p.hi && (p.hi_open ? !(v < *p.hi) : !(v <= *p.hi))) return false;
  return true;
}

static std::string unit_note(const ParamSpec& p) {
  const char* u = canonical_unit(p.dim);
  return (u && *u) ? std::string(" ") + u : std::string();
}

Params Schema::validate(const YAML::Node& node, const std::string& prefix, const std::string& file,
                        Diagnostics& diag, const std::vector<std::string>& extra_keys) const {
  Params out;
  out.set_path(prefix);
  out.set_mark(mark_of(node, file));
  {
    std::vector<std::string> declared;
    for (const auto& p : params_) declared.push_back(p.name);
    for (const auto& e : extra_keys) declared.push_back(e);
    out.set_declared(std::move(declared));
  }
  auto kp = [&](const std::string& k) { return prefix.empty() ? k : prefix + "." + k; };
  const SourceMark self = mark_of(node, file);

  bool is_map = node.IsDefined() && node.IsMap();
  if (node.IsDefined() && !node.IsNull() && !is_map) {
    diag.add(self, prefix, "expected a map of parameters (key: value), got " +
                               std::string(node.IsSequence() ? "a list" : "a single value"));
  }

  std::map<std::string, YAML::Node> given;
  if (is_map) {
    std::vector<std::string> known;
    for (const auto& p : params_) known.push_back(p.name);
    for (const auto& e : extra_keys) known.push_back(e);
    for (auto it = node.begin(); it != node.end(); ++it) {
      const YAML::Node& k = it->first;
      if (!k.IsScalar()) {
        diag.add(mark_of(k, file), prefix, "a key must be a plain name");
        continue;
      }
      std::string key = k.Scalar();
      if (given.count(key)) {
        diag.add(mark_of(k, file), kp(key), "duplicate key (first given at line " +
                                                std::to_string(mark_of(given[key], file).line) + ")");
        continue;
      }
      if (std::find(extra_keys.begin(), extra_keys.end(), key) != extra_keys.end()) {
        given[key] = it->second;
        continue;
      }
      if (key == "<<") {
        diag.add(mark_of(k, file), kp(key),
                 "YAML merge keys ('<<: *anchor') are not supported by the deck reader: write the keys out");
        continue;
      }
      if (!find(key)) {
        std::string msg = "unknown key '" + key + "'";
        std::string dym = did_you_mean(key, known);
        if (!dym.empty()) msg += "; did you mean '" + dym + "'?";
        if (!name_.empty()) msg += " (in " + name_ + ")";
        diag.add(mark_of(k, file), kp(key), msg);
        continue;
      }
      given[key] = it->second;
    }
  }

  for (const auto& p : params_) {
    auto git = given.find(p.name);
    const std::string path = kp(p.name);
    if (git == given.end()) {
      if (p.type == ParamType::Section) {
        out.set_section(p.name, p.sub->validate(YAML::Node(), path, file, diag), self);
      } else if (p.type == ParamType::SectionList) {
        out.set_sections(p.name, {}, self);
      } else if (p.required) {
        diag.add(self, path, "missing required key '" + p.name + "' (" + param_type_name(p.type) +
                                 unit_note(p) + ": " + p.doc + ")");
      } else if (p.def) {
        out.set(p.name, *p.def, self, false);
      }
      continue;
    }
    const YAML::Node& v = git->second;
    const SourceMark m = mark_of(v, file);
    auto bad = [&](const std::string& msg) { diag.add(m, path, msg); };
    auto scalar_text = [&](std::string* s) {
      if (!v.IsScalar()) {
        bad(std::string("expected a ") + param_type_name(p.type) + ", got " +
            (v.IsSequence() ? "a list" : v.IsMap() ? "a map" : "nothing"));
        return false;
      }
      *s = v.Scalar();
      return true;
    };
    switch (p.type) {
      case ParamType::Bool: {
        std::string s;
        bool b;
        if (!scalar_text(&s)) break;
        if (!parse_bool(s, &b)) {
          bad("expected true or false, got '" + s + "'");
          break;
        }
        out.set(p.name, b, m);
        break;
      }
      case ParamType::Int: {
        std::string s;
        long long i;
        if (!scalar_text(&s)) break;
        if (!parse_int(s, &i)) {
          bad("expected an integer, got '" + s + "'");
          break;
        }
        if (!in_range(p, static_cast<double>(i))) {
          bad("value " + s + " is out of range " + p.range_str());
          break;
        }
        out.set(p.name, i, m);
        break;
      }
      case ParamType::Real: {
        std::string s, why;
        if (!scalar_text(&s)) break;
        auto q = parse_quantity(s, p.dim, &why);
        if (!q) {
          bad(why);
          break;
        }
        if (!in_range(p, *q)) {
          bad("value " + s + " (= " + fmt_real(*q) + unit_note(p) + ") is out of range " +
              p.range_str());
          break;
        }
        out.set(p.name, *q, m);
        break;
      }
      case ParamType::String: {
        std::string s;
        if (!scalar_text(&s)) break;
        out.set(p.name, s, m);
        break;
      }
      case ParamType::Choice: {
        std::string s;
        if (!scalar_text(&s)) break;
        if (std::find(p.choices.begin(), p.choices.end(), s) == p.choices.end()) {
          std::string msg = "'" + s + "' is not one of: " + p.range_str();
          std::string dym = did_you_mean(s, p.choices);
          if (!dym.empty()) msg += "; did you mean '" + dym + "'?";
          bad(msg);
          break;
        }
        out.set(p.name, s, m);
        break;
      }
      case ParamType::RealList: {
        if (!v.IsSequence()) {
          bad("expected a list of numbers, e.g. [1 mm, 2 mm]");
          break;
        }
        std::vector<double> l;
        bool ok = true;
        for (std::size_t i = 0; i < v.size(); ++i) {
          std::string why;
          if (!v[i].IsScalar()) {
            diag.add(mark_of(v[i], file), path + "[" + std::to_string(i) + "]", "expected a number");
            ok = false;
            continue;
          }
          auto q = parse_quantity(v[i].Scalar(), p.dim, &why);
          if (!q) {
            diag.add(mark_of(v[i], file), path + "[" + std::to_string(i) + "]", why);
            ok = false;
            continue;
          }
          if (!in_range(p, *q)) {
            diag.add(mark_of(v[i], file), path + "[" + std::to_string(i) + "]",
                     "value out of range " + p.range_str());
            ok = false;
            continue;
          }
          l.push_back(*q);
        }
        if (ok && p.list_size >= 0 && static_cast<int>(l.size()) != p.list_size) {
          bad("expected exactly " + std::to_string(p.list_size) + " values, got " +
              std::to_string(l.size()));
          ok = false;
        }
        if (ok) out.set(p.name, l, m);
        break;
      }
      case ParamType::StringList: {
        if (!v.IsSequence()) {
          bad("expected a list, e.g. [a, b]");
          break;
        }
        std::vector<std::string> l;
        bool ok = true;
        for (std::size_t i = 0; i < v.size(); ++i) {
          if (!v[i].IsScalar()) {
            diag.add(mark_of(v[i], file), path + "[" + std::to_string(i) + "]", "expected a string");
            ok = false;
            continue;
          }
          l.push_back(v[i].Scalar());
        }
        if (ok) out.set(p.name, l, m);
        break;
      }
      case ParamType::Section:
        out.set_section(p.name, p.sub->validate(v, path, file, diag), m);
        break;
      case ParamType::SectionList: {
        if (!v.IsSequence() && !v.IsNull()) {
          bad("expected a list of sections (each item starts with '- ')");
          break;
        }
        std::vector<Params> items;
        if (v.IsSequence())
          for (std::size_t i = 0; i < v.size(); ++i)
            items.push_back(p.sub->validate(v[i], path + "[" + std::to_string(i) + "]", file, diag));
        out.set_sections(p.name, std::move(items), m);
        break;
      }
    }
  }
  return out;
}

std::string Schema::table(bool markdown) const {
  std::ostringstream os;
  if (markdown) {
    auto esc = [](std::string t) {
      std::string o;
      for (char ch : t) o += (ch == '|') ? std::string("\\|") : std::string(1, ch);
      return o;
    };
    os << "| parameter | type | default | unit | range | description |\n";
    os << "|---|---|---|---|---|---|\n";
    for (const auto& p : params_) {
      os << "| `" << p.name << "` | " << param_type_name(p.type) << " | " << p.default_str()
         << " | " << canonical_unit(p.dim) << " | " << esc(p.range_str()) << " | " << esc(p.doc) << " |\n";
      if (p.sub && p.type == ParamType::Section) {
        for (const auto& q : p.sub->params())
          os << "| `" << p.name << "." << q.name << "` | " << param_type_name(q.type) << " | "
             << q.default_str() << " | " << canonical_unit(q.dim) << " | " << esc(q.range_str()) << " | "
             << esc(q.doc) << " |\n";
      }
    }
  } else {
    for (const auto& p : params_) {
      os << "  " << std::left << std::setw(24) << p.name << " " << std::setw(15)
         << param_type_name(p.type) << " default: " << p.default_str();
      if (*canonical_unit(p.dim)) os << "  unit: " << canonical_unit(p.dim);
      if (!p.range_str().empty()) os << "  range: " << p.range_str();
      os << "\n      " << p.doc << "\n";
      if (p.sub && p.type != ParamType::Choice) {
        std::istringstream sub(p.sub->table(false));
        std::string line;
        while (std::getline(sub, line)) os << "    " << line << "\n";
      }
    }
  }
  return os.str();
}

// ---------------------------------------------------------------------------
void Params::set(const std::string& key, Value v, SourceMark m, bool given) {
  if (!values_.count(key) && !sections_.count(key) && !lists_.count(key)) order_.push_back(key);
  values_[key] = std::move(v);
  marks_[key] = std::move(m);
  given_[key] = given;
}
void Params::set_first(const std::string& key, Value v, SourceMark m, bool given) {
  set(key, std::move(v), std::move(m), given);
  order_.erase(std::find(order_.begin(), order_.end(), key));
  order_.insert(order_.begin(), key);
}
void Params::set_section(const std::string& key, Params p, SourceMark m) {
  if (!values_.count(key) && !sections_.count(key) && !lists_.count(key)) order_.push_back(key);
  sections_[key] = std::move(p);
  marks_[key] = std::move(m);
}
void Params::set_sections(const std::string& key, std::vector<Params> p, SourceMark m) {
  if (!values_.count(key) && !sections_.count(key) && !lists_.count(key)) order_.push_back(key);
  lists_[key] = std::move(p);
  marks_[key] = std::move(m);
}

bool Params::has(const std::string& key) const {
  return values_.count(key) || sections_.count(key) || lists_.count(key);
}
bool Params::given(const std::string& key) const {
  auto it = given_.find(key);
  return it != given_.end() && it->second;
}
const Value* Params::value(const std::string& key) const {
  auto it = values_.find(key);
  return it == values_.end() ? nullptr : &it->second;
}
const Value& Params::at(const std::string& key) const {
  auto it = values_.find(key);
  if (it == values_.end())
    throw ParameterError(path(key), "parameter '" + path(key) + "' read but not present" +
                                        (sections_.count(key) || lists_.count(key) ? " (it is a section)" : ""));
  return it->second;
}
static const char* held_type(const Value& v) {
  switch (v.index()) {
    case 0: return "a bool";
    case 1: return "an int";
    case 2: return "a real";
    case 3: return "a string";
    case 4: return "a list of reals";
    default: return "a list of strings";
  }
}
#define PERITHERM_PARAM_TYPE(cond, key, what)                                                      \
  do {                                                                                             \
    if (!(cond))                                                                                   \
      throw ParameterError(path(key), "parameter '" + path(key) + "' read as " what " but it is " + \
                                          held_type(v));                                           \
  } while (0)
double Params::real(const std::string& key) const {
  const Value& v = at(key);
  if (auto* i = std::get_if<long long>(&v)) return static_cast<double>(*i);
  PERITHERM_PARAM_TYPE(std::holds_alternative<double>(v), key, "a real");
  return std::get<double>(v);
}
long long Params::integer(const std::string& key) const {
  const Value& v = at(key);
  PERITHERM_PARAM_TYPE(std::holds_alternative<long long>(v), key, "an int");
  return std::get<long long>(v);
}
bool Params::boolean(const std::string& key) const {
  const Value& v = at(key);
  PERITHERM_PARAM_TYPE(std::holds_alternative<bool>(v), key, "a bool");
  return std::get<bool>(v);
}
const std::string& Params::string(const std::string& key) const {
  const Value& v = at(key);
  PERITHERM_PARAM_TYPE(std::holds_alternative<std::string>(v), key, "a string");
  return std::get<std::string>(v);
}
const std::vector<double>& Params::reals(const std::string& key) const {
  const Value& v = at(key);
  PERITHERM_PARAM_TYPE(std::holds_alternative<std::vector<double>>(v), key, "a list of reals");
  return std::get<std::vector<double>>(v);
}
const std::vector<std::string>& Params::strings(const std::string& key) const {
  const Value& v = at(key);
  PERITHERM_PARAM_TYPE(std::holds_alternative<std::vector<std::string>>(v), key, "a list of strings");
  return std::get<std::vector<std::string>>(v);
}
#undef PERITHERM_PARAM_TYPE
const Params& Params::section(const std::string& key) const {
  auto it = sections_.find(key);
  if (it == sections_.end()) throw ParameterError(path(key), "section '" + path(key) + "' read but not present");
  return it->second;
}
const std::vector<Params>& Params::sections(const std::string& key) const {
  auto it = lists_.find(key);
  if (it == lists_.end()) throw ParameterError(path(key), "section list '" + path(key) + "' read but not present");
  return it->second;
}
void Params::set_declared(std::vector<std::string> keys) {
  declared_ = std::make_shared<const std::vector<std::string>>(std::move(keys));
}
std::optional<double> Params::optional_real(const std::string& key) const {
  if (declared_ && std::find(declared_->begin(), declared_->end(), key) == declared_->end())
    throw ParameterError(path(key), "parameter '" + path(key) + "' read but not declared by the schema");
  if (!values_.count(key)) return std::nullopt;
  return real(key);
}
SourceMark Params::mark(const std::string& key) const {
  auto it = marks_.find(key);
  return it == marks_.end() ? self_ : it->second;
}
void Params::error(const std::string& key, const std::string& message) const {
  throw InputError(mark(key), path(key), message);
}

void Params::emit(YAML::Emitter& out) const {
  out << YAML::BeginMap;
  for (const auto& key : order_) {
    out << YAML::Key << key << YAML::Value;
    if (auto it = values_.find(key); it != values_.end()) {
      const Value& v = it->second;
      if (auto* b = std::get_if<bool>(&v)) out << *b;
      else if (auto* i = std::get_if<long long>(&v)) out << *i;
      else if (auto* d = std::get_if<double>(&v)) out << fmt_real(*d);
      else if (auto* s = std::get_if<std::string>(&v)) out << *s;
      else if (auto* l = std::get_if<std::vector<double>>(&v)) {
        out << YAML::Flow << YAML::BeginSeq;
        for (double x : *l) out << fmt_real(x);
        out << YAML::EndSeq;
      } else if (auto* ls = std::get_if<std::vector<std::string>>(&v)) {
        out << YAML::Flow << YAML::BeginSeq;
        for (const auto& x : *ls) out << x;
        out << YAML::EndSeq;
      }
    } else if (auto st = sections_.find(key); st != sections_.end()) {
      st->second.emit(out);
    } else if (auto lt = lists_.find(key); lt != lists_.end()) {
      out << YAML::BeginSeq;
      for (const auto& p : lt->second) p.emit(out);
      out << YAML::EndSeq;
    }
  }
  out << YAML::EndMap;
}

}  // namespace peritherm
