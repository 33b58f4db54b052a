# vanishing_fixed_region — hard case: a run whose fixed region would vanish.
# Tests: the front starts at 0 and travels 24 mm; 24 + 10 mm (inactive_beyond) passes
#   the plate end at 30 mm, so no node would stay fixed (rigid-body modes of the whole plate).
# Recorded outcome (docs/hard_cases.md): rejected by the loader before anything runs (exit 2):
#   "inputs/hard/vanishing_fixed_region.yaml:26:10: cold_front.start: the inactive region
#   would vanish before the last step: front end 0.024000 m + inactive_beyond 0.010000 m
#   reaches the plate end at 0.030000 m, leaving no fixed node (rigid-body modes); start
#   the front further left, shorten the run or lower active_region.inactive_beyond".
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
  start: 0 mm                     # front starts at the left edge ...
  increment: 0.06 mm              # ... and travels 24 mm in 400 steps:
active_region:                    # 24 + 10 mm > 30 mm, nothing stays fixed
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
