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
  # test_faults exits 77 (SKIP) where it cannot set up a fault (fork, setrlimit);
  # only there: elsewhere Catch2's exit code is the number of failed assertions.
  set(props TIMEOUT 900)
  if(name STREQUAL "test_faults")
    list(APPEND props SKIP_RETURN_CODE 77)
  endif()
  catch_discover_tests(${name} TEST_PREFIX "${name}:" DISCOVERY_MODE PRE_TEST PROPERTIES ${props})
endforeach()
