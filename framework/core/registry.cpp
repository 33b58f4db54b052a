#include "core/registry.hpp"

#include <dlfcn.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <csetjmp>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "core/error.hpp"

namespace peritherm {

namespace {

// --- guarding a plugin's registration --------------------------------------
// The registration is the plugin's code running inside the kernel before any
// deck is checked. Exceptions are caught by load_library; a crash signal is
// turned into an error with sigsetjmp/siglongjmp (best effort: the jump skips
// the destructors of the frames it leaves, so the caller must not keep using
// the library -- load_library drops its entries and the deck is rejected); a
// call of exit() ends the program with status 2 and a message instead of a
// silent status 0.
sigjmp_buf g_jump;
volatile sig_atomic_t g_guard_active = 0;
volatile sig_atomic_t g_caught_signal = 0;
std::string g_registering;  // "LIBRARY (deck position)" while a registration runs

void on_crash(int sig) {
  if (g_guard_active) {
    g_caught_signal = sig;
    g_guard_active = 0;
    siglongjmp(g_jump, 1);
  }
  ::signal(sig, SIG_DFL);
  ::raise(sig);
}

void on_exit_during_registration() {
  if (g_registering.empty()) return;
  const std::string msg = "error: " + g_registering +
                          ": the plugin's registration called exit(); nothing was run\n";
  ssize_t ignored = ::write(2, msg.data(), msg.size());
  (void)ignored;
  ::_exit(2);
}

std::string guarded_registration(void (*reg)(Registry&), Registry& self, const std::string& path,
                                 const SourceMark& mark) {
  static bool atexit_installed = false;
  if (!atexit_installed) {
    std::atexit(on_exit_during_registration);
    atexit_installed = true;
  }
  static char altstack[1 << 16];
  stack_t ss{}, old_ss{};
  ss.ss_sp = altstack;
  ss.ss_size = sizeof altstack;
  ::sigaltstack(&ss, &old_ss);
  const int sigs[] = {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT};
  struct sigaction sa {}, old[5];
  sa.sa_handler = on_crash;
  sa.sa_flags = SA_ONSTACK | SA_NODEFER;
  sigemptyset(&sa.sa_mask);
  for (int i = 0; i < 5; ++i) ::sigaction(sigs[i], &sa, &old[i]);
  auto restore = [&] {
    g_guard_active = 0;
    g_registering.clear();
    for (int i = 0; i < 5; ++i) ::sigaction(sigs[i], &old[i], nullptr);
    ::sigaltstack(&old_ss, nullptr);
  };
  g_registering = "plugin library '" + path + "' (" + mark.str() + ")";
  g_caught_signal = 0;
  if (sigsetjmp(g_jump, 1) != 0) {
    const int sig = g_caught_signal;
    restore();
    return std::string("the registration crashed (signal ") + std::to_string(sig) + ", " + strsignal(sig) +
           "); fix or rebuild the plugin";
  }
  g_guard_active = 1;
  try {
    reg(self);
  } catch (...) {
    restore();
    throw;
  }
  restore();
  return {};
}

}  // namespace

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
void Registry::add_thermal(Schema s, Factory<ThermalField> f, bool step_only) {
  Entry e;
  e.thermal = std::move(f);
  e.thermal_step_only = step_only;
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

void Registry::add_command(std::string name, std::string usage, std::function<int(int, char**)> run) {
  if (commands_.count(name))
    throw InputError(SourceMark{origin_, -1, -1}, "commands",
                     "command '" + name + "' is registered twice (" + commands_.at(name).origin + ", " + origin_ + ")");
  commands_[name] = Command{name, std::move(usage), origin_, std::move(run)};
}

const Registry::Command* Registry::command(const std::string& name) const {
  auto it = commands_.find(name);
  return it == commands_.end() ? nullptr : &it->second;
}

std::vector<const Registry::Command*> Registry::commands() const {
  std::vector<const Command*> v;
  for (const auto& [n, c] : commands_) v.push_back(&c);
  return v;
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

void Registry::load_library(const std::string& given_path, const SourceMark& mark) {
  struct stat st;
  if (::stat(given_path.c_str(), &st) != 0)
    throw InputError(mark, "plugins", "plugin library '" + given_path + "' not found");
  std::string path = given_path;
  {
    std::error_code ec;
    auto abs = std::filesystem::absolute(given_path, ec);
    if (!ec) path = abs.lexically_normal().string();
  }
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
  std::string failure;
  std::vector<std::pair<int, std::string>> before;
  for (const auto& [key, e] : entries_) before.push_back(key);
  // Drops what a failed registration added (and nothing registered before it).
  auto drop_new = [&] {
    for (auto it = entries_.begin(); it != entries_.end();)
      it = std::find(before.begin(), before.end(), it->first) == before.end() ? entries_.erase(it) : std::next(it);
  };
  try {
    failure = guarded_registration(reg, *this, path, mark);
  } catch (const InputError& e) {
    origin_ = saved;
    drop_new();
    // Keep the registration's own message (a duplicate name, a bad schema),
    // placed at the deck's plugins entry and naming the library.
    std::vector<Diagnostic> items;
    for (const auto& it : e.items())
      items.push_back({mark, "plugins", "plugin library '" + path + "': registration failed: " + it.message});
    throw InputError(items);
  } catch (const std::exception& e) {
    origin_ = saved;
    drop_new();
    throw InputError(mark, "plugins",
                     "plugin library '" + path + "': registration failed: " + e.what());
  } catch (...) {
    origin_ = saved;
    drop_new();
    throw InputError(mark, "plugins",
                     "plugin library '" + path + "': registration failed with an exception of unknown type");
  }
  origin_ = saved;
  if (!failure.empty()) {
    // A crash inside the registration: the library's state (and maybe the
    // registry's) is unknown; report it and keep nothing of it.
    drop_new();
    throw InputError(mark, "plugins", "plugin library '" + path + "': " + failure);
  }
  handles_.push_back(h);  // kept open for the life of the process
}

}  // namespace peritherm
