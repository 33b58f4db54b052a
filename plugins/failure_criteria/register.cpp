#include "core/registry.hpp"
#include "failure_criteria.hpp"

namespace peritherm::plugins {

void register_failure_criteria(Registry& reg) {
  using namespace peritherm::failure;
  reg.add_failure(CriticalStretch::schema(), [](const Params& p, const Setup& s) {
    return std::make_unique<CriticalStretch>(p, s);
  });
  reg.add_failure(BridgingBonds::schema(), [](const Params& p, const Setup& s) {
    return std::make_unique<BridgingBonds>(p, s);
  });
  reg.add_failure(WeakNodes::schema(), [](const Params& p, const Setup& s) {
    return std::make_unique<WeakNodes>(p, s);
  });
}

}  // namespace peritherm::plugins
