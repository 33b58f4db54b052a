# PMB bond-based thermo-mechanics (Eqs. 4-8, 12) and the paper's NCG solver
# (Algorithm 1). Registers mechanics `pmb` and solver `ncg`; cuda/ holds the
# CUDA backend of both and of the solver linear_pcg's jacobi / block_jacobi
# path (built when PERITHERM_HAVE_CUDA).
peritherm_add_plugin(NAME mechanics_pmb SOURCES pmb_model.cpp ncg_solver.cpp register.cpp
  CUDA_SOURCES cuda/pmb_cuda.cu cuda/ncg_cuda.cu cuda/pcg_cuda.cu cuda/gmg_cuda.cu cuda/step_cuda.cu)
target_compile_options(peritherm_plugin_mechanics_pmb PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra>)
if(PERITHERM_HAVE_CUDA)
  # -lineinfo for profilers; IEEE sqrt/div stay on (nvcc default) for the ieee variant.
  target_compile_options(peritherm_plugin_mechanics_pmb PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:-lineinfo --expt-relaxed-constexpr>)
  # Benchmark of the CUDA force pass and NCG iteration (issue 7; docs/performance.md).
  if(PERITHERM_BUILD_BENCHMARKS)
    add_executable(bench_cuda ${PROJECT_SOURCE_DIR}/tests/bench/bench_cuda.cu)
    target_link_libraries(bench_cuda PRIVATE peritherm_plugin_mechanics_pmb CUDA::cudart)
    target_include_directories(bench_cuda PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
    set_target_properties(bench_cuda PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
  endif()
endif()
