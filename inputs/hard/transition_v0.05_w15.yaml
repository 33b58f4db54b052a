# transition_v0.05_w15 — hard case: near the straight/oscillating transition
#   (Appendix A3, Fig. 6 red circle: v = 0.05 mm/s, w = 15 mm, tabulated field, G0(T)).
# Tests: a delicate regime where small numerical differences change the crack type.
# Scale: delta 0.75 mm, m 3 (w/delta = 20), 7200 nodes; the paper's run is
#   inputs/paper/fig13_delta0.2.yaml. The shipped profiles are computed (docs/thermal.md).
# Small version: as tgap381_multibranch (test_hard_cases.cpp).
# Recorded outcome (docs/hard_cases.md): small version completes, converged, no NaN;
#   37133 force evaluations; crack "irregular", tip at 10.1 mm. Full deck (400 steps, 1 thread):
#   completed, 0 unconverged, 97650 NCG iterations, 391011 force evaluations, 343 s;
#   straight, tip 27.1 mm (the paper, delta 0.2 mm and measured profiles: oscillating).
domain:
  length: 30 mm
  width: 15 mm
  horizon: 0.75 mm
  m: 3
material:
  youngs_modulus: 72 GPa          # Table 1
  density: 2440 kg/m^3            # Table 1
  thermal_expansion: 9e-6 1/K     # soda-lime glass (not in Table 1)
  fracture_energy:
    model: temperature_dependent  # Eq. A2
precracks:
  - start: [0 mm, 0 mm]           # left edge, centre line
    length: 1 mm
    angle: 45
cold_front:
  start: -4.5 mm
  increment: 0.06 mm
  speed: 0.05 mm/s                # Appendix A3 / Fig. 6 red circle
active_region:
  mode: front
  inactive_beyond: 10 mm
thermal:
  type: tabulated                 # shipped profiles (computed, docs/thermal.md)
solver:
  type: ncg                       # Algorithm 1, paper tolerances
failure:
  - type: critical_stretch        # Eq. 9-10
  - type: bridging_bonds          # Eq. 16
    d_min: 0.3
    theta_min: 120
analysis:
  - type: crack
run:
  steps: 400
  output_every: 20
