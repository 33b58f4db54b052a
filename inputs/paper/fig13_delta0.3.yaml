# fig13_delta0.3 — paper Fig. 13 / Appendix A3: delta-convergence at delta = 0.3 mm.
# Set-up: T_gap = 135 degC, v = 0.05 mm/s, w = 15 mm, m = 6, tabulated fields,
#   G0(T) (Eq. A2); near the straight/oscillating transition (Fig. 6, red circle).
# Expected (paper): branching at delta = 0.3 mm (branching at 0.4 and 0.3,
#   oscillating at 0.2 and below, wavelength insensitive to delta).
# Cost: CPU and GPU times in docs/performance.md; not measured for this deck unless listed there.
domain:
  length: 30 mm                   # Table 1
  width: 15 mm
  horizon: 0.3 mm
  m: 6                            # Table 1
material:
  youngs_modulus: 72 GPa          # Table 1
  density: 2440 kg/m^3            # Table 1
  thermal_expansion: 9e-6 1/K     # not in Table 1: soda-lime glass value (about 9e-6 1/K)
  eq10_modulus: bulk_2d           # k = 3E/4 in Eq. 10: decided on the Fig. 5 scan (docs/validation.md, "Pre-registered"), frozen
  fracture_energy:
    model: temperature_dependent   # Eq. A2 (G0_max 3.8, G0_min 1.6 J/m^2, beta 1/14, T0 30 degC)
precracks:
  - start: [0 mm, 0 mm]           # left edge, centre line
    length: 1 mm
    angle: 45
cold_front:
  start: -4.5 mm                  # our choice (the paper gives none)
  increment: 0.015 mm             # Table 1
  speed: 0.05 mm/s
active_region:
  mode: all                       # no clamp: the pre-registered rule of session 7 (docs/validation.md,
                                  # "the clamp of the inactive region"): with the paper's inactive region
                                  # beyond 5 mm into the oven, bonds broke at the clamp's corners in step 0
thermal:
  type: tabulated                 # Sect. 3 / Fig. 1: profiles per speed, Eq. 15 between them
  files: [thermal/profile_v0.05.dat, thermal/profile_v0.3.dat, thermal/profile_v0.5.dat]
solver:
  type: ncg                       # Algorithm 1, eps_LS 1e-5, eps_CG 5e-5
failure:
  - type: critical_stretch        # Eq. 9-10
  - type: bridging_bonds          # Eq. 16
    d_min: 0.3
    theta_min: 120
analysis:
  - type: crack
run:
  steps: 1600                     # Sect. 3: 24 mm of front travel
  output_every: 50
  checkpoint_every: 100
