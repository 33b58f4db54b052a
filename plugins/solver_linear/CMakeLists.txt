# Fast solver for the PMB model: linearised bond kinematics, preconditioned CG
# (Eigen sparse matrix or matrix-free), modified-Newton polish with the true
# force. Registers solver `linear_pcg` (docs/theory.md, "Linearised solver").
peritherm_add_plugin(NAME solver_linear SOURCES linear_pcg.cpp sa_amg.cpp gmg.cpp register.cpp LIBRARIES peritherm_plugin_mechanics_pmb Eigen3::Eigen)
target_compile_options(peritherm_plugin_solver_linear PRIVATE -Wall -Wextra)
