#pragma once
// PERITHERM_HD, PERITHERM_PICK and the hd:: functions live in the kernel's
// core (framework/core/hd.hpp): the failure criteria, the damage of Eq. 11
// and G0(T) of Eq. A2 use them too. This header stays for the includes of
// bond_law.hpp and ncg_steps.hpp.
#include "core/hd.hpp"
