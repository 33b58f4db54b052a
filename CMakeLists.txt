cmake_minimum_required(VERSION 3.20)
project(Peritherm VERSION 0.1.0 LANGUAGES C CXX)

# ---------------------------------------------------------------------------
# Peritherm: plugin-based peridynamic fracture with coupled heat.
# The CPU path is the reference and always builds; CUDA is optional.
# ---------------------------------------------------------------------------
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(PERITHERM_ENABLE_CUDA "Build the CUDA backend when nvcc is found" ON)
option(PERITHERM_BUILD_TESTS "Build the Catch2 test suite" ON)
option(PERITHERM_BUILD_BENCHMARKS "Build the benchmark programs" ON)

include(GNUInstallDirs)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
# An installed `peritherm` finds its libperitherm.so.0 in ../lib of wherever
# the prefix is (relocatable); system libraries are found as usual.
if(NOT DEFINED CMAKE_INSTALL_RPATH)
  set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
endif()
# The plugin ABI: set in framework/CMakeLists.txt (configured into core/version.hpp).

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(SUNDIALS CONFIG QUIET)

set(PERITHERM_HAVE_CUDA OFF)
if(PERITHERM_ENABLE_CUDA)
  include(CheckLanguage)
  check_language(CUDA)
  if(CMAKE_CUDA_COMPILER)
    if(NOT DEFINED CMAKE_CUDA_ARCHITECTURES)
      set(CMAKE_CUDA_ARCHITECTURES 90)
    endif()
    enable_language(CUDA)
    find_package(CUDAToolkit REQUIRED)
    set(PERITHERM_HAVE_CUDA ON)
  endif()
endif()
message(STATUS "Peritherm: CUDA backend ${PERITHERM_HAVE_CUDA}; SUNDIALS ${SUNDIALS_FOUND}")
# MPI (optional): `mpirun -n R peritherm sweep ...` spreads a sweep's cases over ranks.
option(PERITHERM_ENABLE_MPI "Build the MPI sweep when an MPI is found" ON)
set(PERITHERM_HAVE_MPI OFF)
if(PERITHERM_ENABLE_MPI)
  find_package(MPI COMPONENTS CXX QUIET)
  if(MPI_CXX_FOUND)
    set(PERITHERM_HAVE_MPI ON)
  endif()
endif()
message(STATUS "Peritherm: MPI sweep ${PERITHERM_HAVE_MPI}")

include(PerithermPlugins)

add_subdirectory(framework)
add_subdirectory(plugins)
add_subdirectory(framework/app)

if(PERITHERM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(PERITHERM_BUILD_BENCHMARKS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/tests/bench/CMakeLists.txt)
  add_subdirectory(tests/bench)
endif()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/data/thermal/generator/CMakeLists.txt)
  add_subdirectory(data/thermal/generator)  # make_profiles (data/thermal, docs/thermal.md)
endif()

# --- exported CMake package: find_package(Peritherm) for out-of-tree plugins ---
include(CMakePackageConfigHelpers)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/PerithermConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMajorVersion)
configure_file(cmake/PerithermConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/PerithermConfig.cmake @ONLY)
export(EXPORT PerithermTargets NAMESPACE Peritherm:: FILE ${CMAKE_CURRENT_BINARY_DIR}/PerithermTargets.cmake)
install(EXPORT PerithermTargets NAMESPACE Peritherm:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/Peritherm)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/PerithermConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/PerithermConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/Peritherm)
