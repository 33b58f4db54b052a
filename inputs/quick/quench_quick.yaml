# quench_quick — a small quench scene that runs on 2 CPU cores in seconds (the README's first command).
#
# Reproduces: the set-up of Sect. 4.1-4.2 (Fig. 5) at a coarse horizon: a hot,
#   45-degree-notched glass plate (w = 10 mm, L = 30 mm) moved into cold water
#   under the analytical thermal field of Eq. A1, critical stretch (Eq. 9-10)
#   plus the bridging-bond criterion (Eq. 16).
# Expected outcome: a crack that leaves the notch and grows along the plate.
#   At this horizon (delta = 0.8 mm, w/delta = 12.5; the paper uses 0.4 mm and
#   m = 6) the crack path is not the paper's: Appendix A3 shows that a large
#   horizon changes the crack type. This deck is for trying the pipeline.
# Solver: linear_pcg with AMG (the fast solver; 8-11 s of CPU for the 400 steps) gives the
#   same crack as ncg here (branched, 2 branches, tip x 20.1 mm vs 20.4 mm with ncg:
#   docs/validation.md). The paper's solver, Algorithm 1: --set 'solver={type: ncg}'
#   (81-116 s on a quiet 2-core machine; the paper decks in inputs/paper/ use it).
# Cost: measured in docs/performance.md (quick decks).
domain:
  length: 30 mm
  width: 10 mm
  horizon: 0.8 mm
  m: 3
material:
  youngs_modulus: 72 GPa          # Table 1
  density: 2440 kg/m^3            # Table 1
  thermal_expansion: 9e-6 1/K     # not in Table 1: soda-lime glass value
  fracture_energy:
    model: constant
    G0: 3.8 J/m^2                 # Table 1 (30 degC)
precracks:
  - start: [0 mm, 0 mm]           # left edge, centre line
    length: 1 mm
    angle: 45                     # degrees
cold_front:
  start: -4.5 mm                  # keeps an inactive region to the last step
  increment: 0.06 mm              # 1/4.4 of dx (paper: 0.015 mm = dx/4.4)
active_region:
  mode: front
  inactive_beyond: 10 mm          # gap h = 5 mm + 5 mm into the oven (Fig. 1)
thermal:
  type: analytical                # Eq. A1
  T0: 20 degC
  T_gap: 181 degC                 # Fig. 5c
  H: 10 mm
  L_D: 1 mm
solver:                           # linearised bond force, preconditioned CG, modified-Newton
  type: linear_pcg                # polish with the true force, ncg fallback (docs/performance.md,
  preconditioner: amg             # "Fast solver: linear_pcg")
  amg_lag: 20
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
output:
  fields: [displacement, temperature, damage, velocity]
execution:
  threads: 1                      # one thread: 8-11 s of CPU for the run (2 threads on a quiet
                                  # machine: 7.5 s wall, docs/performance.md); on 2 cores shared
                                  # with other jobs (load 15-19) 2 spinning OpenMP threads took
                                  # 9 min 20 s, 1 thread 38.5 s
