# isolated_node — hard case: a node with every bond broken from the start.
# Tests: four short cuts box the node (i, j) = (37, 9) at x = 10.0 mm, y = -2.4667 mm
#   (dx = 0.267 mm): it has no bond (damage 1), zero force, and no stiffness.
# Small version: as tgap381_multibranch (test_hard_cases.cpp).
# Recorded outcome (docs/hard_cases.md): completes, no NaN, damage 1 at the node; its
#   displacement never changes from the initial guess (asserted bit for bit): NCG's
#   residual and search direction are zero there. Full deck (400 steps, 1 thread):
#   completed, 0 unconverged, 476525 force evaluations, 112 s; branched (2), tip 20.1 mm.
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
  # a box of four cuts, 0.2 mm a side (< dx = 0.267 mm), around the node at
  # (i, j) = (37, 9): x = 10.0 mm, y = -2.467 mm. Every bond of that node
  # crosses the box: it starts with no bond at all (damage 1).
  - start: [9.9 mm, -2.567 mm]
    length: 0.2 mm
    angle: 0
  - start: [10.1 mm, -2.567 mm]
    length: 0.2 mm
    angle: 90
  - start: [10.1 mm, -2.367 mm]
    length: 0.2 mm
    angle: 180
  - start: [9.9 mm, -2.367 mm]
    length: 0.2 mm
    angle: 270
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
