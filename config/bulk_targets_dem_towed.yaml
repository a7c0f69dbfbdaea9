# The DEM's loaded towed screw on run_lab as targets for the fast model (docs/rft.md): P6 at
# 60 rpm carrying 3.5 N (its share of the craft's weight) at free depth, 0.4 s a ratio, the last
# 0.2 s averaged, on the bulk-calibrated 8 mm bed (docs/bulk.md, "The towed screw"):
#   python -m screw_vehicle_sim.studies.bulk towed --config run_lab --load 3.5 --ratios 0,0.5,0.8,1.0,1.2 --duration 0.4
# Tolerances: thrust 0.15 N (the 0.2 s averages' standard errors, 0.03-0.14 N, and the spread
# between two codes on the same rig, up to 0.2 N: docs/dem.md); sinkage 2 mm (a quarter grain).
#   python -m screw_vehicle_sim.studies.bulk fit --model model_rft_lab --targets bulk_targets_dem_towed --fit bed_packing,grain_shape
name: dem_towed_run_lab
targets:
  - {condition: {test: towed, screw: P6, rpm: 60, ratio: 0.0, load_n: 3.5, duration_s: 0.4}, output: towed_thrust_n, value: 1.04, tolerance: 0.15, source: DEM run_lab}
  - {condition: {test: towed, screw: P6, rpm: 60, ratio: 0.0, load_n: 3.5, duration_s: 0.4}, output: towed_sinkage_m, value: 0.0115, tolerance: 0.002, source: DEM run_lab}
  - {condition: {test: towed, screw: P6, rpm: 60, ratio: 0.5, load_n: 3.5, duration_s: 0.4}, output: towed_thrust_n, value: 0.92, tolerance: 0.15, source: DEM run_lab}
  - {condition: {test: towed, screw: P6, rpm: 60, ratio: 0.5, load_n: 3.5, duration_s: 0.4}, output: towed_sinkage_m, value: 0.0123, tolerance: 0.002, source: DEM run_lab}
  - {condition: {test: towed, screw: P6, rpm: 60, ratio: 0.8, load_n: 3.5, duration_s: 0.4}, output: towed_thrust_n, value: -0.15, tolerance: 0.15, source: DEM run_lab}
  - {condition: {test: towed, screw: P6, rpm: 60, ratio: 0.8, load_n: 3.5, duration_s: 0.4}, output: towed_sinkage_m, value: 0.0101, tolerance: 0.002, source: DEM run_lab}
  - {condition: {test: towed, screw: P6, rpm: 60, ratio: 1.0, load_n: 3.5, duration_s: 0.4}, output: towed_thrust_n, value: -0.02, tolerance: 0.15, source: DEM run_lab}
  - {condition: {test: towed, screw: P6, rpm: 60, ratio: 1.0, load_n: 3.5, duration_s: 0.4}, output: towed_sinkage_m, value: 0.0116, tolerance: 0.002, source: DEM run_lab}
  - {condition: {test: towed, screw: P6, rpm: 60, ratio: 1.2, load_n: 3.5, duration_s: 0.4}, output: towed_thrust_n, value: -0.72, tolerance: 0.15, source: DEM run_lab}
  - {condition: {test: towed, screw: P6, rpm: 60, ratio: 1.2, load_n: 3.5, duration_s: 0.4}, output: towed_sinkage_m, value: 0.0139, tolerance: 0.002, source: DEM run_lab}
