#pragma once
namespace peritherm {
class Registry;
// Registers every in-tree plugin (generated: plugins/builtin_plugins.cpp.in).
void register_builtin_plugins(Registry& reg);
}  // namespace peritherm
