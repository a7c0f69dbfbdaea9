materials_file: materials
materials:
  materials:
    glass:
      youngs_modulus_pa: 70000000.0
      poisson: 0.24
      density_kg_m3: 2500.0
    abs:
      youngs_modulus_pa: 1800000000.0
      poisson: 0.35
      density_kg_m3: 1070.0
  interactions:
  - pair:
    - glass
    - glass
    restitution: 0.97
    static_friction: 0.16
    rolling_friction: 2.5e-05
  - pair:
    - glass
    - abs
    restitution: 0.7
    static_friction: 0.174
    rolling_friction: 0.162
terrain: rft
bed: null
rft_file: null
rft:
  penetration_coefficient: 14.929552199700135
  drag_factor: 0.9807631147029234
  friction: null
  grain_material: glass
  lateral_pressure_k: 0.5
  bulk_density_kg_m3: 1509.2329545454545
  surface_z_m: 0.0
  grain_diameter_m: 0.008
  regularization_fraction: 0.005
  leading_ramp: 0.05
  inertial_coefficient: 0.0
  interval_s: 0.002
  jacobian_every: 4
  single_precision: false
  newton_iterations: 6
  newton_trigger: 0.25
  crease_deg: 30.0
  provenance: fitted to DEM plate intrusion in the grains of run_coarse (sphere, d
    = 8 mm, packing 0.604) by terrain.calibrate on 2026-12-14, git bdca55c
craft:
  screw: P4
  screw_mesh:
    segments_per_turn: 32
    flight_radial_segments: 6
    hub_segments: 32
  body:
    screw_spacing_m: 0.08
    pontoon_length_m: 0.08
    pontoon_width_m: 0.045
    pontoon_height_m: 0.045
    pontoon_centre_x_m: 0.0
    pontoon_centre_z_m: 0.0505
    electronics_length_m: 0.085
    electronics_width_m: 0.075
    electronics_height_m: 0.035
  markers:
    positions_m:
    - - 0.04
      - 0.0
      - 0.118
    - - -0.035
      - 0.03
      - 0.118
    - - -0.025
      - -0.03
      - 0.118
    min_distance_difference_m: 0.005
  screw_material: abs
  body_material: abs
  chassis_mass_kg: 0.62
  drive:
    motor:
      rated_v: 12.0
      no_load_rpm: 200.0
      no_load_current_a: 0.2
      stall_torque_nm: 2.0593965
      stall_current_a: 5.5
      gear_ratio: 50.0
      encoder_counts_per_motor_rev: 64
      rotor_inertia_kg_m2: 3.0e-06
    driver:
      supply_v: 12.0
      address: 128
      motor: 1
      source_resistance_ohm: 0.0
      current_limit_a: null
    firmware:
      pid_rate_hz: 30
      kp: 20
      kd: 12
      ki: 0
      ko: 50
      max_pwm: 255
      auto_stop_s: 2.0
      host_loop_rate_hz: 30.0
    host_counts_per_rev: null
run:
  rpm: 60.0
  duration_s: 2.5
  gravity: earth
  slope_deg: 0.0
  motor_start_s: 0.0
  command_period_s: 0.5
  drop_gap_m: 0.0005
  rear_clearance_m: 0.01
  coupling_steps: 10
  log_every_s: 10.0
  steady:
    window_s: 0.2
    min_half_turns: 1.0
    tolerance: 0.1
    floor_m_s: 0.001
    min_duration_s: 0.5
    max_tilt_rad: 0.7
  moving_window:
    enabled: false
    ahead_m: 0.03
    slab_m: 0.03
cache_dir: null
