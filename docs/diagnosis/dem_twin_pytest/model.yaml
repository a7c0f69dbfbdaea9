base: run_dem_small
overrides: {}
duration_s: 1.5
scale_duration_with_gravity: true
mocap:
  rate_hz: 120.0
  noise_std_m: 0.0002
  latency_s: 0.005
  dropout_probability: 0.01
  min_markers: 3
  stamp: receive
  seed: 0
effects:
  gear_ratio_error:
    ratio_scale: 1.2402633399180765
plugins: []
seeds: 4
