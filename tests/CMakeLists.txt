# One test executable per source file (tests/<area>/test_*.cpp), so a build
# error in one area does not hide the others; all share one Catch2 main.
find_package(Catch2 2 REQUIRED)
include(Catch)
add_library(peritherm_catch_main OBJECT main.cpp)
target_link_libraries(peritherm_catch_main PUBLIC Catch2::Catch2)
file(GLOB_RECURSE test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/test_*.cpp)
foreach(src ${test_sources})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src} $<TARGET_OBJECTS:peritherm_catch_main>)
  target_link_libraries(${name} PRIVATE peritherm peritherm_builtin Catch2::Catch2 Eigen3::Eigen)
  if(TARGET SUNDIALS::cvode)
    target_link_libraries(${name} PRIVATE SUNDIALS::cvode)
  endif()
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${HDF5_C_INCLUDE_DIRS})
  target_compile_definitions(${name} PRIVATE
    PERITHERM_SOURCE_DIR="${PROJECT_SOURCE_DIR}" PERITHERM_BINARY_DIR="${PROJECT_BINARY_DIR}"
    PERITHERM_EXE="$<TARGET_FILE:peritherm_app>")
  set_target_properties(${name} PROPERTIES ENABLE_EXPORTS ON RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  add_dependencies(${name} peritherm_app)
  # SKIP_RETURN_CODE: a test that cannot run here exits with it (support/skip.hpp) and shows as skipped
  catch_discover_tests(${name} TEST_PREFIX "${name}:" DISCOVERY_MODE PRE_TEST PROPERTIES TIMEOUT 900 SKIP_RETURN_CODE 77)
endforeach()

# Install to a temporary prefix, build the example plugin against the install
# with find_package(Peritherm), run the installed peritherm with it (issue 20).
add_test(NAME install:example_plugin
  COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
          -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install_test -DCXX=${CMAKE_CXX_COMPILER}
          -DBUILD_TYPE=${CMAKE_BUILD_TYPE} -P ${CMAKE_CURRENT_SOURCE_DIR}/install/test_install.cmake)
set_tests_properties(install:example_plugin PROPERTIES TIMEOUT 900 SKIP_REGULAR_EXPRESSION "SKIP: ")
# The MPI sweep (issue #17): its own executable, reported as SKIP (exit 77)
# when the build has no MPI or mpirun is missing.
add_executable(sweep_mpi_check mpi/sweep_mpi_check.cpp)
target_link_libraries(sweep_mpi_check PRIVATE Catch2::Catch2)
target_include_directories(sweep_mpi_check PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(sweep_mpi_check PRIVATE PERITHERM_EXE="$<TARGET_FILE:peritherm_app>"
  PERITHERM_BINARY_DIR="${PROJECT_BINARY_DIR}"
  PERITHERM_HAVE_MPI=$<BOOL:${PERITHERM_HAVE_MPI}>)
set_target_properties(sweep_mpi_check PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
add_dependencies(sweep_mpi_check peritherm_app)
foreach(t same restart faults)
  add_test(NAME sweep_mpi:${t} COMMAND sweep_mpi_check "[${t}]")
  set_tests_properties(sweep_mpi:${t} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900 RUN_SERIAL ON)
endforeach()

# docs/scripts/paper_ensemble.py (Figs. 6-8 run in pieces across device sessions): its jobs,
# csv, fit, ingest and plot logic on synthetic summaries in a temporary folder. Debian's
# /usr/bin/python3 first (numpy, matplotlib, PyYAML); a group whose module is missing exits 77
# and shows as skipped, never as passed.
find_program(PERITHERM_TEST_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT PERITHERM_TEST_PYTHON)
  find_program(PERITHERM_TEST_PYTHON NAMES python3)
endif()
# docs/scripts/gmg_profile.py (the per-kernel table of tests/gpu/profile_gmg.sh's ncu CSV) on a synthetic CSV.
if(PERITHERM_TEST_PYTHON)
  add_test(NAME scripts:gmg_profile COMMAND ${PERITHERM_TEST_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/scripts/test_gmg_profile.py)
  set_tests_properties(scripts:gmg_profile PROPERTIES TIMEOUT 60)
endif()
# compare_results (the path / displacement comparison of docs/performance.md) on quick-deck results,
# also files without displacement (output.fields [damage], as the device batches write them).
if(PERITHERM_TEST_PYTHON)
  add_test(NAME scripts:compare_results COMMAND ${PERITHERM_TEST_PYTHON}
    ${CMAKE_CURRENT_SOURCE_DIR}/scripts/test_compare_results.py $<TARGET_FILE:peritherm_app> $<TARGET_FILE:compare_results>)
  set_tests_properties(scripts:compare_results PROPERTIES TIMEOUT 300)
endif()
# cpu_batch: docs/scripts/cpu_batch.sh (paper cases on the CPU, resumable) with the built peritherm.
# device_batch: tests/gpu/device_batch.sh with BACKEND=cpu (the estimate skip, cases one after the other).
# device_batch_resume: a case cut by its limit goes on (--resume) in the next batch on the machine.
foreach(g jobs csv fit compare ingest plot cpu_batch device_batch device_batch_resume)
  if(PERITHERM_TEST_PYTHON)
    add_test(NAME paper_ensemble:${g}
      COMMAND ${PERITHERM_TEST_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/scripts/test_paper_ensemble.py ${g})
    set_tests_properties(paper_ensemble:${g} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300
      ENVIRONMENT "PERITHERM_APP=$<TARGET_FILE:peritherm_app>")
  else()
    add_test(NAME paper_ensemble:${g} COMMAND ${CMAKE_COMMAND} -E echo "SKIP: no python3")
    set_tests_properties(paper_ensemble:${g} PROPERTIES SKIP_REGULAR_EXPRESSION "SKIP: ")
  endif()
endforeach()
