# tgap381_multibranch — hard case: T_gap = 381 degC, the paper's multiple branching (Fig. 5f).
# Tests: many bonds breaking per step, several crack fronts at once, the solver's
#   iteration count when the crack branches (the most expensive regime).
# Scale: quench_quick's coarse grid (delta 0.8 mm, m 3, 4256 nodes), 400 steps of
#   0.06 mm; the paper's resolution is inputs/paper/fig5f_tgap381.yaml.
# Small version (tests/regression/test_hard_cases.cpp): --set domain.length=15e-3
#   cold_front.start=0 run.steps=40 run.output_every=40 execution.threads=1.
# Recorded outcome (docs/hard_cases.md): small version completes, every solve converged,
#   no NaN; 29709 force evaluations; crack straight over its first 3 mm (too short to branch).
#   Full deck (400 steps, 1 thread): completed, 0 unconverged, 156788 NCG iterations,
#   628177 force evaluations, 141 s; three parallel cracks from the cold edge (analysis:
#   branched, 3 branches), tip x = 20.9 mm.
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
  increment: 0.06 mm
active_region:
  mode: front
  inactive_beyond: 10 mm
thermal:
  type: analytical                # Eq. A1
  T0: 20 degC
  T_gap: 381 degC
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
