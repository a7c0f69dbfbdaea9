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
    static_friction: 0.30000000000000004
    rolling_friction: 0.19419454858809518
  - pair:
    - glass
    - abs
    restitution: 0.7
    static_friction: 0.174
    rolling_friction: 0.162
bed_settle:
  insertion_packing: 0.3
  pour_restitution: 0.3
  drag_time_s: 0.01
  settle_speed_m_s: 0.002
  relax_steps: 4000
  max_time_s: 5.0
  settling_friction: 0.1691466797347645
