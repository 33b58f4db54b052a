#pragma once
// Version and plugin ABI. A shared-library plugin must report the ABI it was
// built against; the kernel refuses a mismatch.
#define PERITHERM_VERSION_STRING "0.1.0"
#define PERITHERM_ABI_VERSION 3  // 2: Solver::statistics; 3: Params keeps its declared keys, Registry::Entry::thermal_step_only

#if defined(__GNUC__)
#define PERITHERM_EXPORT __attribute__((visibility("default")))
#else
#define PERITHERM_EXPORT
#endif

namespace peritherm {
class Registry;
}

// Entry point of a shared-library plugin. In the plugin's one .cpp:
//   PERITHERM_PLUGIN_ENTRY(reg) { reg.add_failure(...); }
#define PERITHERM_PLUGIN_ENTRY(REG)                                                       \
  extern "C" PERITHERM_EXPORT int peritherm_plugin_abi_version() { return PERITHERM_ABI_VERSION; } \
  extern "C" PERITHERM_EXPORT void peritherm_register_plugin(::peritherm::Registry& REG)
