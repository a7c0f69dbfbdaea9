# A small bed of the paper's grains for tests, CI and quick looks (about 3000 grains,
# settles in about a minute on two cores). Same grains and numerics as bed.yaml.
materials_file: materials
bed:
  length_m: 0.03
  width_m: 0.03
  depth_m: 0.024
  wall_material: glass
  seed: 12345
  particles:
    shape: clump2
    aspect_ratio: 1.1
    mean_diameter_m: 0.002
    diameter_std_m: 0.0001
    material: glass
  dem:
    timestep_s: 4.84e-6
    skin_m: 0.0004
