# make_profiles: regenerates data/thermal/profile_v*.dat with the 1D moving-fin
# model, writes the profile comparison CSV for docs/img/thermal_profiles.png, and
# prints the thermal parameter tables for docs/thermal.md (see docs/thermal.md).
add_executable(make_profiles make_profiles.cpp)
target_link_libraries(make_profiles PRIVATE peritherm peritherm_builtin)
set_target_properties(make_profiles PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
