# Benchmark programs (not tests). Output in ${CMAKE_BINARY_DIR}/bin.
add_executable(bench_mechanics bench_mechanics.cpp)
target_link_libraries(bench_mechanics PRIVATE peritherm peritherm_builtin)
set_target_properties(bench_mechanics PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
# Work-precision study (docs/performance.md): compares a results file with a reference run.
add_executable(compare_results compare_results.cpp)
target_link_libraries(compare_results PRIVATE peritherm)
set_target_properties(compare_results PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
# Per-step crack-tip search (crack::TipFinder) on a paper-scale plate (docs/performance.md).
add_executable(bench_crack_tip bench_crack_tip.cpp)
target_link_libraries(bench_crack_tip PRIVATE peritherm peritherm_builtin)
set_target_properties(bench_crack_tip PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
# The 2x2-block sparse product of linear_pcg and sa_amg on a PD-stencil matrix (docs/performance.md).
add_executable(bench_block_csr bench_block_csr.cpp)
target_link_libraries(bench_block_csr PRIVATE peritherm Eigen3::Eigen)
target_include_directories(bench_block_csr PRIVATE ${PROJECT_SOURCE_DIR}/plugins/solver_linear)
set_target_properties(bench_block_csr PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
