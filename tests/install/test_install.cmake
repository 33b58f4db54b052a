# CTest install:example_plugin (issue 20 item 3): install this build to a
# temporary prefix, build the out-of-tree example plugin
# (plugins/examples/energy_criterion) against the *installed* package with
# find_package(Peritherm), and run the installed `peritherm` with it: no
# LD_LIBRARY_PATH, so the install RPATH must find libperitherm.so.0.
#
#   cmake -DBUILD_DIR=... -DSOURCE_DIR=... -DWORK_DIR=... -DCXX=... -DBUILD_TYPE=... -P test_install.cmake
# Prints "SKIP: ..." (the test's SKIP_REGULAR_EXPRESSION) when it cannot run.
foreach(v BUILD_DIR SOURCE_DIR WORK_DIR CXX)
  if(NOT DEFINED ${v})
    message(FATAL_ERROR "test_install.cmake needs -D${v}=...")
  endif()
endforeach()
if(NOT BUILD_TYPE)
  set(BUILD_TYPE Release)
endif()
if(NOT EXISTS ${BUILD_DIR}/cmake_install.cmake)
  message("SKIP: ${BUILD_DIR} has no install rules")
  return()
endif()

function(run_checked what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${what} failed (${rc}):\n${out}\n${err}")
  endif()
  set(last_output "${out}${err}" PARENT_SCOPE)
endfunction()

file(REMOVE_RECURSE ${WORK_DIR})
set(prefix ${WORK_DIR}/prefix)
run_checked("install" ${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${prefix})
set(exe ${prefix}/bin/peritherm)
if(NOT EXISTS ${exe})
  message(FATAL_ERROR "the install has no bin/peritherm")
endif()

# 1. The installed executable starts without the build tree or LD_LIBRARY_PATH.
execute_process(COMMAND ${CMAKE_COMMAND} -E env --unset=LD_LIBRARY_PATH ${exe} --version
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "installed peritherm does not start (${rc}): ${out}${err}")
endif()
message(STATUS "installed: ${out}")

# 2. The example plugin, configured and built against the install only.
set(build ${WORK_DIR}/example)
run_checked("configure the example against the install"
  ${CMAKE_COMMAND} -S ${SOURCE_DIR}/plugins/examples/energy_criterion -B ${build}
  -DCMAKE_PREFIX_PATH=${prefix} -DCMAKE_CXX_COMPILER=${CXX} -DCMAKE_BUILD_TYPE=${BUILD_TYPE})
file(STRINGS ${build}/CMakeCache.txt pdir REGEX "^Peritherm_DIR:")
if(NOT pdir MATCHES "${prefix}")
  message(FATAL_ERROR "find_package(Peritherm) did not find the install: ${pdir}")
endif()
run_checked("build the example" ${CMAKE_COMMAND} --build ${build} -j2)
set(lib ${build}/libbond_energy.so)
if(NOT EXISTS ${lib})
  message(FATAL_ERROR "no ${lib}")
endif()

# 3. The installed peritherm loads it: describe, then a one-step run.
run_checked("describe --plugin" ${CMAKE_COMMAND} -E env --unset=LD_LIBRARY_PATH ${exe} describe --plugin ${lib} bond_energy)
if(NOT last_output MATCHES "bond_energy \\(failure criterion plugin" OR NOT last_output MATCHES "tension_only")
  message(FATAL_ERROR "describe --plugin did not show bond_energy:\n${last_output}")
endif()
file(WRITE ${WORK_DIR}/deck.yaml
"domain: {length: 3 mm, width: 2 mm, horizon: 0.4 mm, m: 3}
plugins: [${lib}]
thermal: {type: uniform, T: 300 K}
active_region: {mode: all}
run: {steps: 1, output_every: 1}
failure: [{type: bond_energy}]
")
run_checked("run with the plugin" ${CMAKE_COMMAND} -E env --unset=LD_LIBRARY_PATH ${exe} run ${WORK_DIR}/deck.yaml
            -o ${WORK_DIR}/out -q)
if(NOT EXISTS ${WORK_DIR}/out/deck.summary.yaml)
  message(FATAL_ERROR "the run wrote no summary")
endif()
file(READ ${WORK_DIR}/out/deck.summary.yaml summary)
if(NOT summary MATCHES "run.status: \"completed\"")
  message(FATAL_ERROR "the run did not complete:\n${summary}")
endif()
message(STATUS "install test passed")
file(REMOVE_RECURSE ${WORK_DIR})
