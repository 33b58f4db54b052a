#pragma once
// Small plugins for kernel tests that must not depend on the physics plugins.
#include <cmath>
#include <limits>
#include <memory>

#include "core/registry.hpp"
#include "core/schema.hpp"
#include "run/plugin.hpp"

namespace peritherm::testing {

// T = value everywhere; optionally NaN at node 0 from step `nan_at_step` on.
class ConstantField : public ThermalField {
 public:
  ConstantField(const Params& p, const Setup&) : T_(p.real("value")), nan_at_(static_cast<int>(p.integer("nan_at_step"))) {}
  void evaluate(const StepInfo& s, std::span<double> T) override {
    for (auto& t : T) t = T_;
    if (nan_at_ >= 0 && s.step >= nan_at_) T[0] = std::numeric_limits<double>::quiet_NaN();
  }
  double default_reference_temperature() const override { return T_; }

 private:
  double T_;
  int nan_at_;
};

inline void register_test_plugins(Registry& reg) {
  Schema s("test_constant", "constant temperature (tests only)");
  s.add_real("value", 300.0, Dimension::Temperature, "temperature").positive();
  s.add_int("nan_at_step", -1, "inject a NaN at node 0 from this step on (-1: never)");
  reg.add_thermal(s, [](const Params& p, const Setup& su) { return std::make_unique<ConstantField>(p, su); });
}

}  // namespace peritherm::testing
