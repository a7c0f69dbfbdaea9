base: run_dem_small
overrides: {}
duration_s: 1.2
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
  payload_mass:
    added_mass_kg: 0.34034826705423354
plugins: []
seeds: 3
