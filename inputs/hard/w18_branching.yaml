# w18_branching — hard case: a wide plate, w = 18 mm, where Fig. 6 shows branching.
# Tests: a large free region (slow NCG convergence) and branching cracks.
# Scale: delta 0.9 mm, m 3 (w/delta = 20, the paper's minimum), analytical field
#   T_gap 181 degC; the paper's branching case uses tabulated fields at delta 0.2 mm.
# Small version: as tgap381_multibranch (test_hard_cases.cpp).
# Recorded outcome (docs/hard_cases.md): small version completes, converged, no NaN;
#   21963 force evaluations; crack straight over 3 mm. Full deck (400 steps, 1 thread):
#   completed, 0 unconverged, 145999 NCG iterations, 584677 force evaluations, 313 s;
#   branched (4 branches), tip 21.2 mm.
domain:
  length: 30 mm
  width: 18 mm
  horizon: 0.9 mm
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
