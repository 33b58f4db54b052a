// Registration of the solver `linear_pcg` (issue 9, item 2): the PMB bond
// force linearised about the reference configuration, solved by a
// preconditioned CG, polished with the true force until Eq. 13b holds.
#include "core/registry.hpp"
#include "core/schema.hpp"
#include "linear_pcg.hpp"

namespace peritherm::plugins {

void register_solver_linear(Registry& reg) {
  reg.add_solver(linear::linear_pcg_schema(), [](const Params& p, const Setup& s) -> std::unique_ptr<Solver> {
    return std::make_unique<linear::LinearPcgSolver>(p, s);
  });
}

}  // namespace peritherm::plugins
