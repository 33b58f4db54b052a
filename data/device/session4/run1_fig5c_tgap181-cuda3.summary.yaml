# Peritherm run summary (SI units)
crack.type: "straight"
crack.wavelength: .nan
crack.amplitude: .nan
crack.tip_x: 0.0207
crack.branches: 1
crack.tip_y: 3.33333333333e-05
crack.tip_z: 0.0012
crack.tip_z_equilibrium: 0.00116666666667
run.status: "completed"
run.steps: 1600
run.wall_seconds: 128.169097514
solver.ncg_iterations: 731063
solver.force_evaluations: 2930538
solver.unconverged_steps: 0
bonds.broken: 43481
grid.nodes: 67500
grid.dx: 6.66666666667e-05
