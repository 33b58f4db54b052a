# notch0 — hard case: the 0-degree notch (Fig. 5g) on the centre line y = 0.
# Tests: a symmetric notch: a symmetric start whose symmetry only round-off breaks;
#   y = 0 lies between two node rows (38 rows), so the cut is unambiguous.
# Small version: as tgap381_multibranch (test_hard_cases.cpp).
# Recorded outcome (docs/hard_cases.md): completes, converged, no NaN; 16964 force
#   evaluations; straight crack, tip at 2.8 mm after 40 steps. Full deck (400 steps, 1 thread):
#   completed, 0 unconverged, 447408 force evaluations, 154 s; branched (2), tip 20.1 mm.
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
  - start: [0 mm, 0 mm]           # left edge, centre line (y = 0 lies between two node rows)
    length: 1 mm
    angle: 0                      # the 0-degree notch (Fig. 5g)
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
