file(GLOB app_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(peritherm_app ${app_sources})
set_target_properties(peritherm_app PROPERTIES OUTPUT_NAME peritherm RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
target_link_libraries(peritherm_app PRIVATE peritherm peritherm_builtin)
target_include_directories(peritherm_app PRIVATE ${PROJECT_SOURCE_DIR}/framework ${HDF5_C_INCLUDE_DIRS})
# Export symbols so run-time plugins resolve against the same kernel.
set_target_properties(peritherm_app PROPERTIES ENABLE_EXPORTS ON)
install(TARGETS peritherm_app RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
