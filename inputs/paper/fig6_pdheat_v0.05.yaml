# fig6_pdheat_v0.05 — the v = 0.05 mm/s column of Fig. 6 (issue 16 item 7) with the steady
#   profile of pd_heat's model at that speed instead of the shipped tabulated file:
#   thermal/profile_pdheat_v0.05.dat (beside this deck), written by
#   peritherm thermal-profile inputs/paper/fig13_pd_heat.yaml --speed 0.05mm/s -o inputs/paper/thermal/profile_pdheat_v0.05.dat
#   (0.05 s on the CPU; fig13_pd_heat.yaml's heat block = the physics of the shipped profiles).
# Measured: that profile equals data/thermal/profile_v0.05.dat to 1e-4 K at every sample (the
#   files' rounding; same x samples; 10-90 % of the 20-155 degC rise from x = 0.17 to 7.44 mm
#   in both, 50 % at 2.92 mm), so this deck's field is the tabulated deck's: run it only to
#   confirm; the difference item 7 asks about is the transient one (fig13_pd_heat.yaml).
# Sweep the widths as Fig. 6: --set domain.width=6mm (v stays 0.05 mm/s: one profile only).
domain:
  length: 30 mm                   # Table 1
  width: 15 mm
  horizon: 0.2 mm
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
  type: tabulated                 # one computed profile (pd_heat model, 1D steady limit)
  files: [thermal/profile_pdheat_v0.05.dat]   # beside this deck: pd_heat steady profile, v = 0.05 mm/s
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
