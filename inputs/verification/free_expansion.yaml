# free_expansion — uniform heating of a free plate (verification).
# Expected: the unrestricted thermal expansion u = alpha dT (x - x_c, y) is the
# exact solution; the solver stops at its first check (zero force, zero
# iterations) and no bond breaks.
domain:
  length: 6 mm
  width: 4 mm
  horizon: 0.4 mm
  m: 4
material:
  thermal_expansion: 9e-6 1/K
  reference_temperature: 20 degC
active_region:
  mode: all
thermal:
  type: uniform
  T: 120 degC
failure:
  - type: critical_stretch
run:
  steps: 2
  output_every: 1
