# Dynamic solvers (issue 22): `verlet` (explicit dynamics, velocity Verlet,
# bonds breaking inside the time loop) and `adr` (adaptive dynamic
# relaxation to the quasi-static equilibrium). They use the MechanicsModel
# interface and the stopping scales of ncg (mechanics_pmb/ncg_steps.hpp).
# cuda/ holds verlet's device time loop (the kernels of the half kicks and
# the drift, on the cuda pmb model's device view), built with the CUDA backend.
peritherm_add_plugin(NAME solver_dynamic SOURCES adr_solver.cpp verlet_solver.cpp register.cpp
  CUDA_SOURCES cuda/verlet_cuda.cu
  LIBRARIES peritherm_plugin_mechanics_pmb)
target_compile_options(peritherm_plugin_solver_dynamic PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra>)
if(PERITHERM_HAVE_CUDA)
  target_compile_options(peritherm_plugin_solver_dynamic PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:-lineinfo --expt-relaxed-constexpr>)
endif()
