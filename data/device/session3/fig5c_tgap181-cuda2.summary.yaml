# Peritherm run summary (SI units)
crack.type: "irregular"
crack.wavelength: .nan
crack.amplitude: .nan
crack.tip_x: 0.00276666666667
crack.branches: 1
crack.tip_y: -0.000735465891091
crack.tip_z: 0.00126666666667
crack.tip_z_equilibrium: 0.0013425
run.status: "completed"
run.steps: 400
run.wall_seconds: 11.456549308
solver.ncg_iterations: 57899
solver.force_evaluations: 232450
solver.unconverged_steps: 0
bonds.broken: 5952
grid.nodes: 67500
grid.dx: 6.66666666667e-05
