# large_increment — hard case: a cold-front increment (0.4 mm) larger than dx (0.267 mm).
# Tests: the loader's warning, and a run where many bonds qualify per step.
# Small version: test_hard_cases.cpp with run.steps=6.
# Recorded outcome (docs/hard_cases.md): warning "cold_front.increment exceeds the grid
#   spacing dx = 0.000267 m: ..."; the run completes, converged, no NaN.
#   Full deck (60 steps = 24 mm, 1 thread): completed, 0 unconverged, 75312 force
#   evaluations, 38 s; straight, tip 20.9 mm.
domain:
  length: 30 mm
  width: 10 mm
  horizon: 0.8 mm
  m: 3
material:
  youngs_modulus: 72 GPa          # Table 1
  density: 2440 kg/m^3            # Table 1
  thermal_expansion: 9e-6 1/K     # soda-lime glass (not in Table 1)
  fracture_energy:
    model: constant
    G0: 3.8 J/m^2                 # Table 1
precracks:
  - start: [0 mm, 0 mm]           # left edge, centre line
    length: 1 mm
    angle: 45
cold_front:
  start: -4.5 mm                  # keeps an inactive region to the last step
  increment: 0.4 mm
active_region:
  mode: front
  inactive_beyond: 10 mm
thermal:
  type: analytical                # Eq. A1
  T0: 20 degC
  T_gap: 181 degC
  H: 10 mm
  L_D: 1 mm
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
  steps: 60
  output_every: 5
