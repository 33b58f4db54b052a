# Failure criteria (issue 5): critical_stretch (Eqs. 9-10, G0(T) of Eq. A2)
# and bridging_bonds (Eq. 16), and weak_nodes (not in the paper). See docs/failure.md. cuda/ holds their device
# implementations (issue 15: the failure rounds on the GPU), built with the
# CUDA backend; they work on the cuda pmb model's device view, hence the
# link to mechanics_pmb.
peritherm_add_plugin(NAME failure_criteria
  SOURCES critical_stretch.cpp bridging_bonds.cpp weak_nodes.cpp register.cpp
  CUDA_SOURCES cuda/criteria_cuda.cu
  LIBRARIES peritherm_plugin_mechanics_pmb)
# The bond law (Eqs. 6, 7) of the pmb model: the criterion forms the
# mechanical stretch with the same header-only code as the force kernel.
target_include_directories(peritherm_plugin_failure_criteria PRIVATE ${PROJECT_SOURCE_DIR}/plugins/mechanics_pmb)
target_compile_options(peritherm_plugin_failure_criteria PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra>)
if(PERITHERM_HAVE_CUDA)
  target_compile_options(peritherm_plugin_failure_criteria PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:-lineinfo --expt-relaxed-constexpr>)
endif()
