# An out-of-tree Peritherm plugin: its own CMake project, built against an
# installed (or build-tree) Peritherm package, loaded at run time from a deck:
#
#   cmake -S . -B build -DPeritherm_DIR=/path/to/peritherm/build   # or its install prefix
#   cmake --build build
#   # deck:  plugins: [path/to/build/libbond_energy.so]
#   #        failure: [{type: bond_energy}]
#
# See docs/plugins.md.
cmake_minimum_required(VERSION 3.20)
project(peritherm_bond_energy LANGUAGES CXX)

find_package(Peritherm REQUIRED)

add_library(bond_energy SHARED bond_energy.cpp)
target_link_libraries(bond_energy PRIVATE Peritherm::peritherm)
