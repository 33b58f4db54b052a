#pragma once
// A small quench deck for end-to-end tests of the step driver (test_driver, test_dynamic):
// a 12 x 4 mm plate, delta 0.8 mm, m 3 (45 x 15 nodes), the analytical field sweeping past
// a 45-degree notch, big steps so that bonds break within a few dozen steps. Tests change it
// with --set overrides (load_deck_string's sets).
namespace peritherm_test {
inline const char* kSmallQuench = R"(domain: {length: 12 mm, width: 4 mm, horizon: 0.8 mm, m: 3}
material: {thermal_expansion: 9e-6 1/K}
precracks:
  - {start: [0 mm, 0 mm], length: 1 mm, angle: 45}
cold_front: {start: -3 mm, increment: 0.12 mm}
active_region: {mode: front, inactive_beyond: 7 mm}
thermal: {type: analytical, T0: 20 degC, T_gap: 300 degC, H: 4 mm, L_D: 1 mm}
failure:
  - type: critical_stretch
  - type: bridging_bonds
analysis:
  - type: crack
run: {steps: 16, output_every: 4, checkpoint_every: 0}
)";
}  // namespace peritherm_test
