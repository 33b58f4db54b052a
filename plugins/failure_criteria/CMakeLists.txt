# Failure criteria (issue 5): critical_stretch (Eqs. 9-10, G0(T) of Eq. A2)
# and bridging_bonds (Eq. 16). See docs/failure.md.
peritherm_add_plugin(NAME failure_criteria
  SOURCES critical_stretch.cpp bridging_bonds.cpp register.cpp)
# The bond law (Eqs. 6, 7) of the pmb model: the criterion forms the
# mechanical stretch with the same header-only code as the force kernel.
target_include_directories(peritherm_plugin_failure_criteria PRIVATE ${PROJECT_SOURCE_DIR}/plugins/mechanics_pmb)
