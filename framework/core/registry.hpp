#pragma once
// The plugin registry: an object (not a global) mapping (kind, type name) to
// the type's parameter schema and factory. Duplicate names are rejected.
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "core/schema.hpp"
#include "core/version.hpp"

namespace peritherm {

class ThermalField;
class MechanicsModel;
class Solver;
class FailureCriterion;
class Analysis;
struct Setup;

enum class PluginKind { Thermal, Mechanics, Solver, Failure, Analysis };
const char* kind_name(PluginKind k);      // "thermal field", ...
const char* kind_section(PluginKind k);   // deck section: "thermal", "mechanics", ...

template <class T>
using Factory = std::function<std::unique_ptr<T>(const Params&, const Setup&)>;

class Registry {
 public:
  struct Entry {
    PluginKind kind = PluginKind::Thermal;
    Schema schema;
    std::string origin;  // "builtin" or the shared library path
    Factory<ThermalField> thermal;
    Factory<MechanicsModel> mechanics;
    Factory<Solver> solver;
    Factory<FailureCriterion> failure;
    Factory<Analysis> analysis;
    // Thermal fields: evaluate(step) depends on the step alone (no state), so
    // the kernel may evaluate it at any step in any order -- it does at the
    // first and the last step to check the temperatures before the run.
    bool thermal_step_only = false;
  };

  void add_thermal(Schema s, Factory<ThermalField> f);
  // As above, for a field whose evaluate(step) depends on the step alone.
  void add_thermal(Schema s, Factory<ThermalField> f, bool step_only);
  void add_mechanics(Schema s, Factory<MechanicsModel> f);
  void add_solver(Schema s, Factory<Solver> f);
  void add_failure(Schema s, Factory<FailureCriterion> f);
  void add_analysis(Schema s, Factory<Analysis> f);

  // A `peritherm NAME ...` sub-command provided by a plugin (e.g. the crack
  // analysis' `analyze`), so the app runs plugin tools without including plugin
  // headers. `run` gets argv from NAME on and returns the exit code.
  struct Command {
    std::string name, usage, origin;
    std::function<int(int, char**)> run;
  };
  void add_command(std::string name, std::string usage, std::function<int(int, char**)> run);
  const Command* command(const std::string& name) const;
  std::vector<const Command*> commands() const;

  const Entry* find(PluginKind k, const std::string& name) const;
  std::vector<std::string> names(PluginKind k) const;
  std::vector<const Entry*> all() const;
  // Finds a type by name across kinds (for `describe TYPE`).
  std::vector<const Entry*> find_any(const std::string& name) const;

  // Load a shared-library plugin: dlopen, check the ABI, call its entry.
  // Errors (missing file, missing symbol, ABI mismatch, duplicate names, an
  // exception thrown by the registration) throw InputError at `mark`, naming
  // the library. A crash (SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT) inside the
  // registration is caught the same way, on a best-effort basis (the process
  // must stop soon after: docs/plugins.md); exit() called by the registration
  // ends the program with exit status 2 and a message naming the library.
  // Entries from the library record its absolute path as their origin.
  void load_library(const std::string& path, const SourceMark& mark);

  void set_origin(std::string o) { origin_ = std::move(o); }

 private:
  void add(PluginKind k, Schema s, Entry e);
  std::map<std::pair<int, std::string>, Entry> entries_;
  std::string origin_ = "builtin";
  std::vector<void*> handles_;
  std::map<std::string, Command> commands_;
};

}  // namespace peritherm
