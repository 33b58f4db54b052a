#include "core/registry.hpp"

#include <dlfcn.h>
#include <sys/stat.h>

#include "core/error.hpp"

namespace peritherm {

const char* kind_name(PluginKind k) {
  switch (k) {
    case PluginKind::Thermal: return "thermal field";
    case PluginKind::Mechanics: return "mechanics model";
    case PluginKind::Solver: return "solver";
    case PluginKind::Failure: return "failure criterion";
    case PluginKind::Analysis: return "analysis";
  }
  return "?";
}
const char* kind_section(PluginKind k) {
  switch (k) {
    case PluginKind::Thermal: return "thermal";
    case PluginKind::Mechanics: return "mechanics";
    case PluginKind::Solver: return "solver";
    case PluginKind::Failure: return "failure";
    case PluginKind::Analysis: return "analysis";
  }
  return "?";
}

void Registry::add(PluginKind k, Schema s, Entry e) {
  auto key = std::make_pair(static_cast<int>(k), s.name());
  if (s.name().empty()) throw RunError(std::string("a ") + kind_name(k) + " plugin has no name");
  if (entries_.count(key)) {
    throw InputError(SourceMark{origin_, -1, -1}, "",
                     std::string("duplicate ") + kind_name(k) + " plugin name '" + s.name() +
                         "' (already registered by " + entries_.at(key).origin + ")");
  }
  e.kind = k;
  e.schema = std::move(s);
  e.origin = origin_;
  entries_.emplace(key, std::move(e));
}

void Registry::add_thermal(Schema s, Factory<ThermalField> f) {
  Entry e;
  e.thermal = std::move(f);
  add(PluginKind::Thermal, std::move(s), std::move(e));
}
void Registry::add_mechanics(Schema s, Factory<MechanicsModel> f) {
  Entry e;
  e.mechanics = std::move(f);
  add(PluginKind::Mechanics, std::move(s), std::move(e));
}
void Registry::add_solver(Schema s, Factory<Solver> f) {
  Entry e;
  e.solver = std::move(f);
  add(PluginKind::Solver, std::move(s), std::move(e));
}
void Registry::add_failure(Schema s, Factory<FailureCriterion> f) {
  Entry e;
  e.failure = std::move(f);
  add(PluginKind::Failure, std::move(s), std::move(e));
}
void Registry::add_analysis(Schema s, Factory<Analysis> f) {
  Entry e;
  e.analysis = std::move(f);
  add(PluginKind::Analysis, std::move(s), std::move(e));
}

const Registry::Entry* Registry::find(PluginKind k, const std::string& name) const {
  auto it = entries_.find({static_cast<int>(k), name});
  return it == entries_.end() ? nullptr : &it->second;
}

std::vector<std::string> Registry::names(PluginKind k) const {
  std::vector<std::string> v;
  for (const auto& [key, e] : entries_)
    if (key.first == static_cast<int>(k)) v.push_back(key.second);
  return v;
}

std::vector<const Registry::Entry*> Registry::all() const {
  std::vector<const Entry*> v;
  for (const auto& [key, e] : entries_) v.push_back(&e);
  return v;
}

std::vector<const Registry::Entry*> Registry::find_any(const std::string& name) const {
  std::vector<const Entry*> v;
  for (const auto& [key, e] : entries_)
    if (key.second == name) v.push_back(&e);
  return v;
}

void Registry::load_library(const std::string& path, const SourceMark& mark) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0)
    throw InputError(mark, "plugins", "plugin library '" + path + "' not found");
  void* h = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!h) {
    const char* e = ::dlerror();
    throw InputError(mark, "plugins", "cannot load plugin library '" + path + "': " + (e ? e : "?"));
  }
  using AbiFn = int (*)();
  using RegFn = void (*)(Registry&);
  auto abi = reinterpret_cast<AbiFn>(::dlsym(h, "peritherm_plugin_abi_version"));
  auto reg = reinterpret_cast<RegFn>(::dlsym(h, "peritherm_register_plugin"));
  if (!abi || !reg) {
    ::dlclose(h);
    throw InputError(mark, "plugins",
                     "'" + path + "' is not a Peritherm plugin: entry symbol " +
                         (abi ? "peritherm_register_plugin" : "peritherm_plugin_abi_version") +
                         " missing (use PERITHERM_PLUGIN_ENTRY)");
  }
  const int v = abi();
  if (v != PERITHERM_ABI_VERSION) {
    ::dlclose(h);
    throw InputError(mark, "plugins",
                     "plugin '" + path + "' was built for plugin ABI " + std::to_string(v) +
                         " but this Peritherm has ABI " + std::to_string(PERITHERM_ABI_VERSION) +
                         "; rebuild it against this version");
  }
  // The same compiler family and C++ standard library: the interfaces pass
  // std::string, std::vector and std::map across the boundary.
  using TagFn = const char* (*)();
  auto tag = reinterpret_cast<TagFn>(::dlsym(h, "peritherm_plugin_abi_tag"));
  const std::string plugin_tag = tag ? tag() : "(no ABI tag)";
  if (plugin_tag != PERITHERM_ABI_TAG) {
    ::dlclose(h);
    throw InputError(mark, "plugins",
                     "plugin '" + path + "' was built with " + plugin_tag + " but this Peritherm with " +
                         PERITHERM_ABI_TAG + "; rebuild it with the same compiler and standard library");
  }
  const std::string saved = origin_;
  origin_ = path;
  try {
    reg(*this);
  } catch (...) {
    origin_ = saved;
    throw;
  }
  origin_ = saved;
  handles_.push_back(h);  // kept open for the life of the process
}

}  // namespace peritherm
