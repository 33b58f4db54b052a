# fig5c_initiation — the crack's initiation from the notch in the Fig. 5c scene, with
# explicit dynamics (solver verlet, issue 22), against the quasi-static solve of the same deck.
#
# Set-up: Fig. 5c (Sect. 4.2; T_gap = 181 degC, analytical field Eq. A1, w = 10 mm, L = 30 mm,
#   delta = 0.4 mm, 45-degree 1 mm notch, Eq. 9-10 + Eq. 16, eq10_modulus bulk_2d as
#   inputs/paper/fig5c_tgap181.yaml), REDUCED to fit ~10 min of one CPU thread: m = 3
#   (dx = 0.133 mm; the paper's m = 6 is the job in data/device/next/dyn_jobs.txt), the front
#   from -1.5 mm in increments of 0.03 mm (dx / 4.4, the paper's ratio) over 150 load steps
#   (4.5 mm of front travel: the first millimetres of the crack).
# Time-scaled loading (docs/validation.md, "Quasi-static assumption at initiation"): each
#   load step is integrated over time_steps * dt = 400 * 0.7 dt_crit ~ 6 us, so the front moves
#   at ~5 m/s instead of 0.05-0.5 mm/s; that is still 1/600 of the Rayleigh speed (~3.1 km/s)
#   and a load step lasts ~3.5 crossings of the plate width by the longitudinal wave. Light
#   viscous damping (1e5 1/s: e-folding 10 us, ~10 % over a 1 us crack jump) removes the ring
#   of the held-field load increments. The thermal field is held during a load step.
# Quasi-static comparison: the same deck with --set 'solver={type: linear_pcg, preconditioner: amg}'.
# Cost: docs/validation.md.
domain:
  length: 30 mm
  width: 10 mm
  horizon: 0.4 mm
  m: 3
material:
  youngs_modulus: 72 GPa          # Table 1
  density: 2440 kg/m^3            # Table 1
  thermal_expansion: 9e-6 1/K
  eq10_modulus: bulk_2d           # as inputs/paper/fig5c_tgap181.yaml
  fracture_energy:
    model: constant
    G0: 3.8 J/m^2                 # Table 1
precracks:
  - start: [0 mm, 0 mm]
    length: 1 mm
    angle: 45
cold_front:
  start: -1.5 mm
  increment: 0.03 mm
active_region:
  mode: front
  inactive_beyond: 10 mm
thermal:
  type: analytical
  T0: 20 degC
  T_gap: 181 degC
  H: 10 mm
  L_D: 1 mm
solver:
  type: verlet
  time_steps: 400                 # per load step, of 0.7 dt_crit
  damping: 1e5                    # 1/s
failure:
  - type: critical_stretch
  - type: bridging_bonds
    d_min: 0.3
    theta_min: 120
analysis:
  - type: crack
run:
  steps: 150
  output_every: 10
output:
  fields: [displacement, damage, velocity]
execution:
  threads: 1
