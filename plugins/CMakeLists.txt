# Every folder here with a CMakeLists.txt is an in-tree plugin (see
# cmake/PerithermPlugins.cmake). examples/ holds out-of-tree projects and is
# not added here.
file(GLOB children RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
list(SORT children)
foreach(child ${children})
  if(IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${child} AND NOT child STREQUAL "examples"
     AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${child}/CMakeLists.txt)
    add_subdirectory(${child})
  endif()
endforeach()

# Generate the builtin registration table.
get_property(names GLOBAL PROPERTY PERITHERM_BUILTIN_PLUGINS)
set(decls "")
set(calls "")
set(targets "")
foreach(n ${names})
  string(APPEND decls "void register_${n}(Registry&);\n")
  string(APPEND calls "  register_${n}(reg);\n")
  list(APPEND targets peritherm_plugin_${n})
endforeach()
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/builtin_plugins.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/builtin_plugins.cpp @ONLY)
add_library(peritherm_builtin STATIC ${CMAKE_CURRENT_BINARY_DIR}/builtin_plugins.cpp)
target_link_libraries(peritherm_builtin PUBLIC peritherm ${targets})
