# PMB bond-based thermo-mechanics (Eqs. 4-8, 12) and the paper's NCG solver
# (Algorithm 1). Registers mechanics `pmb` and solver `ncg`; cuda/ holds the
# CUDA backend of both and of the solver linear_pcg's jacobi / block_jacobi
# path (built when PERITHERM_HAVE_CUDA).
if(PERITHERM_HAVE_CUDA AND NOT DEFINED CMAKE_CUDA20_STANDARD_COMPILE_OPTION)
  # CMake < 3.27 does not know that nvcc >= 12 takes -std=c++20 (the kernel
  # headers need C++20: std::span); tell it, for the targets of this folder.
  set(CMAKE_CUDA20_STANDARD_COMPILE_OPTION "-std=c++20")
  set(CMAKE_CUDA20_EXTENSION_COMPILE_OPTION "-std=c++20")
endif()
peritherm_add_plugin(NAME mechanics_pmb SOURCES pmb_model.cpp ncg_solver.cpp register.cpp
  CUDA_SOURCES cuda/pmb_cuda.cu cuda/ncg_cuda.cu cuda/pcg_cuda.cu)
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
