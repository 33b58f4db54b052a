domain:
  length: 0.03
  width: 0.015
  horizon: 0.0002
  m: 6
  x0: 0
  max_nodes: 20000000
material:
  youngs_modulus: 7.2e+10
  density: 2440
  thermal_expansion: 9e-06
  conductivity: 1
  heat_capacity: 840
  eq10_modulus: bulk_2d
  fracture_energy:
    model: temperature_dependent
    G0: 3.8
    G0_max: 3.8
    G0_min: 1.6
    beta: 0.07142857143
    T0: 303.15
    below_T0: clamp
cold_front:
  start: -0.0045
  increment: 1.5e-05
  speed: 5e-05
active_region:
  mode: all
  inactive_beyond: 0.01
  release_step: 0
  freeze_behind: 0
  freeze_release: verify
precracks:
  - start: [0, 0]
    length: 0.001
    angle: 45
thermal:
  type: tabulated
  files: [thermal/profile_v0.05.dat, thermal/profile_v0.3.dat, thermal/profile_v0.5.dat]
  clamp_speed: false
mechanics:
  type: pmb
  kernel: conical
  cuda_fp64: fast
  cuda_threads_per_node: auto
solver:
  type: linear_pcg
  eps_cg: 5e-05
  linear_rtol: 0.5
  preconditioner: gmg
  operator: assembled
  max_linear_iterations: 2000
  polish: true
  max_corrections: 10
  backtrack: 3
  fallback: ncg
  ic_shift: 0.001
  amg_aggregate: 3
  amg_smoothing: 2
  amg_filter: 1
  amg_lag: 0
  amg_remap: false
  amg_fine_precision: fp64
  gmg_aggregate: 3
  gmg_smoothing: 1
  gmg_omega: 0.8
  gmg_cycle: 1
  gmg_scale: 1.5
  gmg_coarse: 100
  gmg_lag: 10
  incremental: true
  reuse: true
  on_failure: stop
failure:
  - type: critical_stretch
    enabled: true
  - type: bridging_bonds
    enabled: true
    d_min: 0.3
    theta_min: 120
    min_velocity: 1e-30
    relative_min_velocity: 1e-09
analysis:
  - type: crack
    threshold: 0.35
    notch_length: 0.001
    min_advance_horizons: 2
    straight_amplitude_fraction: 0.02
    straight_amplitude_cells: 3
    min_wavelengths: 1.5
    single_branch_fraction: 0.9
    dying_ratio: 0.5
    branch_length_fraction: 0.1
    branch_length_cells: 18
    min_piece_horizons: 1
    gap_columns: 1
    link_cells: 1
run:
  steps: 1600
  output_every: 0
  checkpoint_every: 100
  checkpoint_minutes: 10
  resolve: false
  max_rounds: 20
  warm_start: extrapolate
  progress_seconds: 10
output:
  directory: ""
  fields: [damage]
  bonds: false
execution:
  backend: cuda
  precision: fp64
  threads: 0
  failure_rounds: auto
