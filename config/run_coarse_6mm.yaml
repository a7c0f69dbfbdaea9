# The coarse run with 6 mm glass spheres instead of 8 mm: the candidate for a coarse bed that
# bears the craft (the 8 mm bed lets it sink 27 mm at rest and does not slip; see
# docs/reproduction.md). 2.4x the grains of run_coarse and a 25 % shorter step: about 3x the cost.
materials_file: materials
bed:
  length_m: 0.24
  width_m: 0.20
  depth_m: 0.07
  wall_material: glass
  seed: 12345
  particles:
    shape: sphere
    mean_diameter_m: 0.006
    diameter_std_m: 0.0003
    material: glass
  dem:
    timestep_s: null          # 15 % of the Rayleigh time of the smallest grain (1.24e-5 s)
    rayleigh_fraction: 0.15
    skin_m: 0.0012            # 0.2 d, as in the default bed
craft:
  screw: P6
run:
  rpm: 60
  duration_s: 2.5             # the paper's simulated duration (2.5-3 s)
  gravity: earth
  coupling_steps: 10          # coupling interval 1.24e-4 s
  moving_window:
    enabled: true
    ahead_m: 0.04             # five grains of undisturbed bed ahead of the screw tips
    slab_m: 0.04
