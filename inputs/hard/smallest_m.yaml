# smallest_m — hard case: the smallest allowed m = 2 (schema range [2, 24]).
# Tests: the coarsest stencil (dx = delta / 2 = 0.4 mm, 1875 nodes); m = 1 is rejected.
# Small version: as tgap381_multibranch (test_hard_cases.cpp).
# Recorded outcome (docs/hard_cases.md): completes with the warning "domain.m = 2 is
#   below 4"; --set domain.m=1 is an input error (exit 2) naming domain.m.
#   Full deck (400 steps, 1 thread): completed, 0 unconverged, 522641 force evaluations,
#   59 s; straight, tip 20.2 mm.
domain:
  length: 30 mm
  width: 10 mm
  horizon: 0.8 mm
  m: 2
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
  increment: 0.06 mm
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
  steps: 400
  output_every: 20
