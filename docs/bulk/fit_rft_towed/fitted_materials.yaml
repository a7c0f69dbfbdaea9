rft:
  penetration_coefficient: 228.99943908223707
  drag_factor: 0.5581066061549309
  friction: null
  grain_material: glass
  lateral_pressure_k: 0.5
  bulk_density_kg_m3: 1476.953125
  surface_z_m: 0.0
  grain_diameter_m: 0.008
  regularization_fraction: 0.005
  leading_ramp: 0.05
  inertial_coefficient: 0.0
  interval_s: 0.004
  jacobian_every: 4
  single_precision: false
  newton_iterations: 6
  newton_trigger: 0.25
  crease_deg: 30.0
  provenance: fitted to DEM plate intrusion in the grains of run_lab (sphere, d =
    8 mm, packing 0.591) by studies.rft_calibration on 2026-12-24, git 1a34198
