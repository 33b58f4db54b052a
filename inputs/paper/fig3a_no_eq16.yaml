# fig3a_no_eq16 — paper Fig. 3a: the crack without the bridging-bond criterion.
# Set-up: Sect. 4.1; analytical field (Eq. A1), w = 10 mm, delta = 0.4 mm, m = 6,
#   45-degree 1 mm notch, front step 0.015 mm x 1600. Only the critical-stretch
#   criterion (Eq. 9-10). T_gap is not stated for Fig. 3; we use 181 degC, the
#   stable-oscillation case of Fig. 5c, so this deck and fig4c differ only in Eq. 16.
# Expected (paper): oscillations that attenuate quickly into a straight crack;
#   leftover unbroken bonds bridge the crack (Fig. 3b).
# Cost: CPU and GPU times in docs/performance.md; not measured for this deck unless listed there.
domain:
  length: 30 mm                   # Table 1
  width: 10 mm
  horizon: 0.4 mm
  m: 6                            # Table 1
material:
  youngs_modulus: 72 GPa          # Table 1
  density: 2440 kg/m^3            # Table 1
  thermal_expansion: 9e-6 1/K     # not in Table 1: soda-lime glass value (about 9e-6 1/K)
  eq10_modulus: bulk_2d           # k = 3E/4 in Eq. 10: decided on the Fig. 5 scan (docs/validation.md, "Pre-registered"), frozen
  fracture_energy:
    model: constant
    G0: 3.8 J/m^2                 # Table 1 (30 degC)
precracks:
  - start: [0 mm, 0 mm]           # left edge, centre line
    length: 1 mm
    angle: 45
cold_front:
  start: -4.5 mm                  # our choice: keeps an inactive region to step 1600
  increment: 0.015 mm             # Table 1
active_region:
  mode: front
  inactive_beyond: 10 mm          # gap h = 5 mm + 5 mm into the oven (Fig. 1)
thermal:
  type: analytical                # Eq. A1
  T0: 20 degC
  T_gap: 181 degC
  H: 10 mm
  L_D: 1 mm
solver:
  type: ncg                       # Algorithm 1, eps_LS 1e-5, eps_CG 5e-5
failure:
  - type: critical_stretch        # Eq. 9-10
analysis:
  - type: crack
run:
  steps: 1600                     # Sect. 3: 24 mm of front travel
  output_every: 50
  checkpoint_every: 100
