add_executable(peritherm_app main.cpp)
set_target_properties(peritherm_app PROPERTIES OUTPUT_NAME peritherm RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
target_link_libraries(peritherm_app PRIVATE peritherm peritherm_builtin)
# Export symbols so run-time plugins resolve against the same kernel.
set_target_properties(peritherm_app PROPERTIES ENABLE_EXPORTS ON)
install(TARGETS peritherm_app RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
