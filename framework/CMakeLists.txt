# The kernel: libperitherm (shared, so that run-time plugins and the
# executable share one registry and one set of types).
# The plugin ABI: the one number, configured into core/version.hpp (with
# project(VERSION)) and exported in PerithermConfig.cmake.
set(PERITHERM_ABI_VERSION 5)  # 5: DeviceStep, FailureCriterion::device_failure (issue 15), Setup::bonds (issue 21), FailureHook, Solver::save/load, FailureHook::on_device / break_bonds_on_device (issue 22)
set(PERITHERM_ABI_VERSION ${PERITHERM_ABI_VERSION} PARENT_SCOPE)
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/core/version.hpp.in
  ${CMAKE_CURRENT_BINARY_DIR}/configured/core/version.hpp @ONLY)
file(GLOB_RECURSE kernel_sources CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/core/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/input/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/grid/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/state/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/run/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/io/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/backend/*.cpp)
# build_info.cpp: the source commit, regenerated at every build (only rewritten when it changed)
set(PERITHERM_BUILD_INFO_CPP ${CMAKE_CURRENT_BINARY_DIR}/build_info.cpp)
add_custom_target(peritherm_build_info
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${PERITHERM_BUILD_INFO_CPP}
          -P ${PROJECT_SOURCE_DIR}/cmake/BuildInfo.cmake
  BYPRODUCTS ${PERITHERM_BUILD_INFO_CPP}
  COMMENT "build info (source commit)")
add_library(peritherm SHARED ${kernel_sources} ${PERITHERM_BUILD_INFO_CPP})
add_dependencies(peritherm peritherm_build_info)
add_library(Peritherm::peritherm ALIAS peritherm)
# The public headers use C++20 (std::span, ...): propagate it to everything
# that links Peritherm::peritherm, including out-of-tree plugins built
# against the exported package.
target_compile_features(peritherm PUBLIC cxx_std_20)
target_include_directories(peritherm PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
  $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/configured>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/peritherm>)
target_link_libraries(peritherm PUBLIC yaml-cpp OpenMP::OpenMP_CXX PRIVATE ${HDF5_C_LIBRARIES} ${CMAKE_DL_LIBS})
target_include_directories(peritherm PRIVATE ${HDF5_C_INCLUDE_DIRS})
target_compile_definitions(peritherm PUBLIC $<$<BOOL:${PERITHERM_HAVE_CUDA}>:PERITHERM_CUDA_BUILD=1>)
target_compile_options(peritherm PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra>)
set_target_properties(peritherm PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION 0)
install(TARGETS peritherm EXPORT PerithermTargets LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/peritherm
  FILES_MATCHING PATTERN "*.hpp")
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/configured/core/version.hpp
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/peritherm/core)
