#pragma once
// A small hand-made run state for the failure-criterion tests
// (test_failure_*.cpp): grid, stencil, material, bonds and fields, and a
// criterion built through the registry from a YAML snippet, exactly as a
// deck entry `failure: - type: ...` builds it.
#include <yaml-cpp/yaml.h>

#include <memory>
#include <string>

#include "core/error.hpp"
#include "core/registry.hpp"
#include "core/schema.hpp"
#include "run/builtin.hpp"
#include "run/plugin.hpp"

namespace peritherm::test {

struct Scene {
  Grid grid;
  Stencil stencil;
  Material material;
  ColdFront front;
  Log log{Log::Quiet};
  BondState bonds;
  Fields fields;
  double T_ref = 473.15;

  // nx x ny nodes, horizon = m dx.
  Scene(int nx, int ny, int m, double dx = 1e-4) {
    grid = Grid::rectangle(nx * dx, ny * dx, dx, 0.0, -0.5 * ny * dx);
    stencil = Stencil::build(m * dx, m);
    bonds = BondState(grid, stencil);
    fields.resize(grid.size());
    for (auto& t : fields.T) t = T_ref;
  }
  std::size_t N() const { return grid.size(); }
  Setup setup() { return Setup{grid, stencil, material, front, ".", log}; }
  RunState state() { return RunState{grid, stencil, material, bonds, fields, StepInfo{}, T_ref, log}; }
  int offset(int di, int dj) const {
    for (int k = 0; k < stencil.size(); ++k)
      if (stencil.offsets[k].di == di && stencil.offsets[k].dj == dj) return k;
    return -1;
  }
};

inline Registry& builtin_registry() {
  static Registry reg = [] {
    Registry r;
    register_builtin_plugins(r);
    return r;
  }();
  return reg;
}

// Build a failure criterion of `type` from the YAML map `yaml` ("{}" for defaults).
inline std::unique_ptr<FailureCriterion> make_criterion(const Registry& reg, const std::string& type,
                                                        const std::string& yaml, Scene& sc) {
  const Registry::Entry* e = reg.find(PluginKind::Failure, type);
  if (!e) throw RunError("failure type '" + type + "' is not registered");
  Diagnostics diag;
  Params p = e->schema.validate(YAML::Load(yaml), "failure[0]", "test", diag, {"type"});
  diag.raise_if_any();
  return e->failure(p, sc.setup());
}

}  // namespace peritherm::test
