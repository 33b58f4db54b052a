# Failure criteria (issue 5): critical_stretch (Eqs. 9-10, G0(T) of Eq. A2)
# and bridging_bonds (Eq. 16). See docs/failure.md.
peritherm_add_plugin(NAME failure_criteria
  SOURCES critical_stretch.cpp bridging_bonds.cpp register.cpp)
