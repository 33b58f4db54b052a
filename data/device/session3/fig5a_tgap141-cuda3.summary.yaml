# Peritherm run summary (SI units)
crack.type: "irregular"
crack.wavelength: .nan
crack.amplitude: .nan
crack.tip_x: 0.0207
crack.branches: 1
crack.tip_y: 6.5099330997e-05
crack.tip_z: 0.0012
crack.tip_z_equilibrium: 0.00115666666667
run.status: "completed"
run.steps: 1600
run.wall_seconds: 146.622743011
solver.ncg_iterations: 801754
solver.force_evaluations: 3213037
solver.unconverged_steps: 0
bonds.broken: 44566
grid.nodes: 67500
grid.dx: 6.66666666667e-05
