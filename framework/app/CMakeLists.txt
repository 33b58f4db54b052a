file(GLOB app_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(peritherm_app ${app_sources})
set_target_properties(peritherm_app PROPERTIES OUTPUT_NAME peritherm RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
target_link_libraries(peritherm_app PRIVATE peritherm peritherm_builtin)
if(PERITHERM_HAVE_MPI)
  target_link_libraries(peritherm_app PRIVATE MPI::MPI_CXX)
  target_compile_definitions(peritherm_app PRIVATE PERITHERM_HAVE_MPI=1)
endif()
target_include_directories(peritherm_app PRIVATE ${PROJECT_SOURCE_DIR}/framework ${HDF5_C_INCLUDE_DIRS})
# Export symbols so run-time plugins resolve against the same kernel.
set_target_properties(peritherm_app PROPERTIES ENABLE_EXPORTS ON)
install(TARGETS peritherm_app RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# `peritherm plot` runs peritherm_plot.py (matplotlib), found next to the
# executable (build tree) or in share/peritherm/ (installed): plot.cpp.
add_custom_command(OUTPUT ${CMAKE_BINARY_DIR}/bin/peritherm_plot.py
  COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/peritherm_plot.py ${CMAKE_BINARY_DIR}/bin/peritherm_plot.py
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/peritherm_plot.py COMMENT "peritherm_plot.py next to the executable")
add_custom_target(peritherm_plot_script ALL DEPENDS ${CMAKE_BINARY_DIR}/bin/peritherm_plot.py)
add_dependencies(peritherm_app peritherm_plot_script)
install(FILES ${CMAKE_CURRENT_SOURCE_DIR}/peritherm_plot.py DESTINATION ${CMAKE_INSTALL_DATADIR}/peritherm)
