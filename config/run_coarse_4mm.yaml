# The coarse run with 4 mm glass spheres instead of 8 mm: the third point of a grain-size series
# (run_coarse 8 mm, run_coarse_6mm, this; run_paper's 2 mm is the fourth), same bed, craft and
# protocol, to see whether the coarse model's missing slip is a grain-to-gap effect: 4 mm grains
# leave four to nine of them across the flight gaps (17-37 mm), 8 mm two to four (docs/reproduction.md).
# 8x the grains of run_coarse (about 60,000) and half its step: some 16x its cost, about
# 30-40 minutes per simulated second on two cores.
materials_file: materials
bed:
  length_m: 0.24
  width_m: 0.20
  depth_m: 0.07
  wall_material: glass
  seed: 12345
  particles:
    shape: sphere
    mean_diameter_m: 0.004
    diameter_std_m: 0.0002
    material: glass
  dem:
    timestep_s: null          # 15 % of the Rayleigh time of the smallest grain (8.3e-6 s)
    rayleigh_fraction: 0.15
    skin_m: 0.0008            # 0.2 d, as in the default bed
craft:
  screw: P6
run:
  rpm: 60
  duration_s: 2.5             # the paper's simulated duration (2.5-3 s)
  gravity: earth
  coupling_steps: 20          # coupling interval 1.65e-4 s, the coarse run's
  moving_window:
    enabled: true
    ahead_m: 0.04             # the same window as the 8 and 6 mm beds (ten grains here)
    slab_m: 0.04
