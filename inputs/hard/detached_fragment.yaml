# detached_fragment — hard case: a fragment with no path to the fixed region.
# Tests: pre-cracks A (y = 2.5 mm, x 0..3 mm) and B (x = 3 mm, y 2.5..5 mm) cut the
#   corner [0, 3] x [2.5, 5] mm loose from step 0: a free body whose rigid-body modes
#   make the stiffness singular. The solver must neither hang nor give NaN.
# Small version: as tgap381_multibranch (test_hard_cases.cpp).
# Recorded outcome (docs/hard_cases.md): runs to the end, every solve converged.
#   Full deck (400 steps, 1 thread, shared machine): completed, 109910 NCG iterations,
#   440217 force evaluations, 520 s; crack branched (2 branches), tip at x = 20.4 mm.
#   Why right: the fragment's forces are orthogonal to its rigid motions, so NCG never
#   moves it rigidly; it keeps the rigid part of its initial guess (docs/hard_cases.md).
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
  - start: [0 mm, 0 mm]           # the usual 45-degree notch
    length: 1 mm
    angle: 45
  - start: [0 mm, 2.5 mm]         # A: from the left edge, horizontal, 3 mm long ...
    length: 3 mm
    angle: 0
  - start: [3 mm, 2.5 mm]         # B: ... meets a cut up to the top edge (y = 5 mm)
    length: 2.5 mm                # (was 3 mm, past the edge: the same bonds are cut)
    angle: 90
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
