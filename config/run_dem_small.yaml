# The smallest DEM craft run that still drives: for the DEM twin experiment of the
# model-versus-measurement workflow (config/model_dem.yaml, docs/diagnosis.md), where a
# diagnosis takes some 500 runs. Not a reproduction of the paper: 12 mm soft glass spheres
# (below: the step, 2.5e-4 s, is 15x run_coarse's), a bed just wider than the craft (0.13 m) and
# about two grains deeper than it sinks (40 mm), moving window: about 1800 grains, some 12 s of
# one core per simulated second. P6's flights leave 27 mm between them (two grains), P8's 37 mm;
# P4's 17 mm would hold one.
materials_file: materials
# The paper's materials with glass 100x softer still (70 MPa -> 0.7 MPa): not for physics claims.
# The Rayleigh time grows as E^-1/2, so the step is 10x longer; under the craft (about 0.3 N a
# contact on 12 mm grains) the Hertz overlap grows from 0.02 mm to 0.4 mm, 4 % of a grain.
# Friction, rolling friction and restitution, which set the bed's resistance to the screws, are
# the paper's.
materials:
  materials:
    glass: {youngs_modulus_pa: 7.0e+5}
bed:
  length_m: 0.24
  width_m: 0.16
  depth_m: 0.07
  wall_material: glass
  seed: 777
  particles:
    shape: sphere
    mean_diameter_m: 0.012
    diameter_std_m: 0.0006
    material: glass
  dem:
    timestep_s: null          # 15 % of the Rayleigh time of the smallest grain
    rayleigh_fraction: 0.15
    skin_m: 0.0024            # 0.2 d
craft:
  screw: P6
run:
  rpm: 90
  duration_s: 1.5
  gravity: earth
  # four grains clear of the rear wall: at the default 0.01 m (under one grain) the screws
  # jam grains between wall and flights and the craft climbs the wall nose-up (60 of 136 3-s
  # runs pitched beyond 1 rad); at 0.05 m none of 12 baseline runs of 1.5 s at P6/P8 x 60/90
  # rpm tipped. A heavier craft still does: with 0.25 kg more, 3 of 12 tipped and the rest
  # dug in (docs/diagnosis.md)
  rear_clearance_m: 0.05
  coupling_steps: 10
  log_every_s: 60.0
  steady:
    # 12 mm grains: the markers' velocity swings by +-40 % over a fraction of a turn (the
    # craft rocks on two-grain flights); at 0.35, 5 of 12 baseline marker tracks of 1.5 s
    # (P6/P8 x 60/90 rpm, 3 beds) had no steady state, at 0.5 none
    tolerance: 0.5
    min_duration_s: 0.4       # runs of 1.5 s: steady from 0.2-0.9 s
  moving_window:
    enabled: true
    ahead_m: 0.04
    slab_m: 0.04
