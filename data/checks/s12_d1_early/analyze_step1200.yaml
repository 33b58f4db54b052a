# peritherm analyze (SI units; docs/analysis.md, "Classes")
file: "/tmp/d1p.h5"
step: 1200
options: {source: defaults, threshold: 0.35, horizon: 0.0002, notch_tip_x: 0.001, notch_tip_y: 0, x_min: 0.0012}
grid: {nx: 900, ny: 300, dx: 3.33333e-05, width: 0.01}
class: stable_oscillation
type: oscillating
reason: "9 half-waves >= a_thr = 0.2 mm; amplitude 0.489 mm -> 0.283 mm at the tip (ratio 0.58 > 0.5)"
tip_x: 0.0148167
tip_y: 0.000234767
tip_advance: 0.0138167
branches: 1
branch_x: []
edge_cracks: 0
separate_cracks: 0
separate: []
amplitude_threshold: 0.0002
branch_length: 0.001
deviation: 0.000553822
mean_y: 1.93499e-05
single_fraction: 1
measured_x: [0.00121667, 0.0148167]
half_waves: 9
wavelength: 0.00320369
amplitude: 0.000289529
amplitude_start: 0.000488866
amplitude_end: 0.000282859
amplitude_trend: 0.578602
decay_length: 0.0193164
extrema:  # [x, y - mean] of each half-wave of the measured path
  - [0.00121667, 0.000618779]
  - [0.00328333, -0.000488866]
  - [0.00501667, 0.000313712]
  - [0.00658333, -0.000368182]
  - [0.00825, 0.000248384]
  - [0.00985, -0.000289529]
  - [0.0113833, 0.000248504]
  - [0.0128833, -0.000288886]
  - [0.01455, 0.000276831]
damaged_nodes: 1746
chains: 1
