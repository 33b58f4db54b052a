# Dynamic solvers (issue 22): `verlet` (explicit dynamics, velocity Verlet,
# bonds breaking inside the time loop) and `adr` (adaptive dynamic
# relaxation to the quasi-static equilibrium). They use the MechanicsModel
# interface and the stopping scales of ncg (mechanics_pmb/ncg_steps.hpp).
peritherm_add_plugin(NAME solver_dynamic SOURCES adr_solver.cpp verlet_solver.cpp register.cpp
  LIBRARIES peritherm_plugin_mechanics_pmb)
target_compile_options(peritherm_plugin_solver_dynamic PRIVATE -Wall -Wextra)
