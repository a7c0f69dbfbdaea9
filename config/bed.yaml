# Default bed: the paper's 2 mm glass grains (two overlapping spheres, aspect ratio 1.1,
# d = 2 mm +- 0.1 mm truncated at 3 sd) settled in a box. The paper's lab bed is
# 0.20 x 1.00 x 0.15 m (about 5 million grains); its EDEM bed was reduced "to the smallest
# size which showed no wall effects" (size not reported). This default is sized for one
# screw craft run on two cores: 0.12 m long, 0.10 m wide, 0.03 m deep (about 5e4 grains, 1e5 spheres).
# Smaller beds for tests and quick looks are in bed_small.yaml.
materials_file: materials
bed:
  length_m: 0.12
  width_m: 0.10
  depth_m: 0.03
  wall_material: glass
  seed: 12345
  particles:
    shape: clump2
    aspect_ratio: 1.1
    mean_diameter_m: 0.002
    diameter_std_m: 0.0001
    material: glass
  settle:
    insertion_packing: 0.30
    pour_restitution: 0.3
    drag_time_s: 0.01
    settle_speed_m_s: 0.002
    relax_steps: 4000
  dem:
    timestep_s: 4.84e-6     # the paper's step: 15 % of the Rayleigh time of a 1 mm bead
    skin_m: 0.0004          # 0.2 d, as in the LAMMPS peer benchmark
