# quench_quick_tabulated — the quick quench scene under the tabulated thermal
#   field for v = 0.3 mm/s (T_gap = 135 K), G0(T) of Eq. A2.
# Pairs with quench_quick_pd_heat.yaml: same plate and criteria, thermal field
#   computed by peridynamic heat conduction instead (issue: computed field).
# The profiles in data/thermal are COMPUTED (1D moving-fin model), not
#   Ronsin & Perrin's measurements: see docs/thermal.md.
# Expected outcome and cost: docs/validation.md.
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
    model: temperature_dependent  # Eq. A2
precracks:
  - start: [0 mm, 0 mm]           # left edge, centre line
    length: 1 mm
    angle: 45                     # degrees
cold_front:
  start: -4.5 mm                  # keeps an inactive region to the last step
  increment: 0.06 mm              # 1/4.4 of dx (paper: 0.015 mm = dx/4.4)
  speed: 0.3 mm/s                 # selects the v = 0.3 mm/s profile
active_region:
  mode: front
  inactive_beyond: 10 mm          # gap h = 5 mm + 5 mm into the oven (Fig. 1)
thermal:
  type: tabulated                 # shipped profiles (computed, 1D moving fin; T_gap 135 K)
  files: [thermal/profile_v0.05.dat, thermal/profile_v0.3.dat, thermal/profile_v0.5.dat]
solver:
  type: ncg                       # Algorithm 1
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
