# fig13_pd_heat — the Fig. 13 scene (v = 0.05 mm/s, w = 15 mm, T_gap = 135 K, delta = 0.2 mm,
#   m = 6, G0(T)) with the COMPUTED thermal field (pd_heat) instead of the tabulated profile,
#   for the one-way / two-way comparison of issue 21 (docs/heat.md, docs/validation.md).
# Expected: the tabulated deck oscillates at delta = 0.2 mm (paper); pd_heat starts from a
#   plate at the oven temperature, so the first diffusion times differ.
# Cost: 405,000 nodes; the heat solve runs on the host (extrapolated in docs/heat.md).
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
  conductivity: 1.0 W/(m K)       # as the profile generator
  heat_capacity: 819.67 J/(kg K)  # rho c = 2e6 J/(m^3 K): diffusivity 0.5 mm^2/s
precracks:
  - start: [0 mm, 0 mm]           # left edge, centre line
    length: 1 mm
    angle: 45
cold_front:
  start: -4.5 mm                  # our choice: keeps an inactive region to step 1600
  increment: 0.015 mm             # Table 1
  speed: 0.05 mm/s
active_region:
  mode: front
  inactive_beyond: 10 mm          # gap h = 5 mm + 5 mm into the oven (Fig. 1)
thermal:
  type: pd_heat                   # PD transient heat conduction (SUNDIALS CVODE), docs/heat.md
  # The physics of the shipped moving-fin profiles (docs/thermal.md): 0.15 mm plate,
  # water / air / oven exchange; pd_heat's coefficients count both faces (x 2).
  # One-way as written; two-way: --set thermal.coupling=two_way (a broken bond conducts no heat).
  T_bath: 20 degC
  T_oven: 155 degC               # T_bath + T_gap, T_gap = 135 K (Fig. 13)
  T_air: 87.5 degC              # mean of bath and oven (as the shipped profiles)
  thickness: 0.15 mm
  bath: convective
  h_water: 2000 W/(m^2 K)
  gap_mode: convective
  h_air: 20 W/(m^2 K)
  oven: convective
  h_oven: 20 W/(m^2 K)
  heat_bonds: force_carrying      # the same heat bonds one-way and two-way: only the coupling differs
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
