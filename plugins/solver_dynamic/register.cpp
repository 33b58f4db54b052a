// Registration of the dynamic solvers (issue 22): `verlet` (explicit
// dynamics, velocity Verlet) and `adr` (adaptive dynamic relaxation). With
// execution.backend cuda verlet runs its time loop on the device
// (cuda/verlet_cuda.cu; its log line says which loop runs); adr runs on the
// host through the GPU model's host-vector force (a warning says so): no
// device ADR loop is built.
#include "core/log.hpp"
#include "core/registry.hpp"
#include "core/schema.hpp"
#include "dynamic_solvers.hpp"

namespace peritherm::plugins {

void register_solver_dynamic(Registry& reg) {
  reg.add_solver(dynamic::adr_schema(), [](const Params& p, const Setup& s) -> std::unique_ptr<Solver> {
    if (s.backend == "cuda")
      s.log.warn("solver.adr: runs on the host through the model's host-vector force (each force evaluation "
                 "copies u and F between host and GPU); a device ADR loop is not built");
    return std::make_unique<dynamic::AdrSolver>(p, s);
  });
  reg.add_solver(dynamic::verlet_schema(), [](const Params& p, const Setup& s) -> std::unique_ptr<Solver> {
    return std::make_unique<dynamic::VerletSolver>(p, s);
  });
}

}  // namespace peritherm::plugins
