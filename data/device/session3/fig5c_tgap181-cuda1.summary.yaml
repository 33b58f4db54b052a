# Peritherm run summary (SI units)
crack.type: "branched"
crack.wavelength: .nan
crack.amplitude: .nan
crack.tip_x: 0.0205
crack.branches: 2
crack.tip_y: -0.00143333333333
crack.tip_z: 0.001
crack.tip_z_equilibrium: 0.000978333333333
run.status: "completed"
run.steps: 1600
run.wall_seconds: 162.808374043
solver.ncg_iterations: 898199
solver.force_evaluations: 3599905
solver.unconverged_steps: 0
bonds.broken: 83923
grid.nodes: 67500
grid.dx: 6.66666666667e-05
