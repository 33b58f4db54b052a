# quench_quick_pd_heat — the quick quench scene with the COMPUTED thermal field:
#   peridynamic transient heat conduction of the moving plate (pd_heat), coupled
#   one-way into the mechanics; otherwise identical to quench_quick_tabulated.
# Expected: the plate starts at the oven temperature, so the field needs a few
#   diffusion times to reach the moving-fin steady state; the crack then
#   follows the same regime as under the tabulated field. Outcome and cost:
#   docs/validation.md.
domain:
  length: 30 mm
  width: 10 mm
  horizon: 0.8 mm
  m: 3
material:
  youngs_modulus: 72 GPa          # Table 1
  density: 2440 kg/m^3            # Table 1
  thermal_expansion: 9e-6 1/K     # not in Table 1: soda-lime glass value
  conductivity: 1.0 W/(m K)       # as the profile generator
  heat_capacity: 819.67 J/(kg K)  # rho c = 2e6 J/(m^3 K): diffusivity 0.5 mm^2/s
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
  type: pd_heat                   # PD transient heat conduction (SUNDIALS CVODE)
  # The same physics as the moving-fin model behind data/thermal/profile_v0.3.dat
  # (docs/thermal.md): 0.15 mm plate, water / air / oven exchange; pd_heat's
  # coefficients count both faces, the profile generator's one face (x 2).
  T_bath: 20 degC
  T_oven: 155 degC
  T_air: 87.5 degC
  thickness: 0.15 mm
  bath: convective
  h_water: 2000 W/(m^2 K)
  gap_mode: convective
  h_air: 20 W/(m^2 K)
  oven: convective
  h_oven: 20 W/(m^2 K)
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
