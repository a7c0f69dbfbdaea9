# RFT medium calibrated against the DEM (python -m screw_vehicle_sim.studies.rft_calibration
#   --config run_lab --out config/rft_lab.yaml); a run configuration takes it with
# `rft_file: rft_lab` (terrain: rft; run_rft_lab). Calibrated on run_lab's bed (8 mm glass
# spheres with the bulk-calibrated contact of materials_lab.yaml, poured at settling friction
# 0.25: packing 0.591) with a 48 mm plate, 35 mm deep, 20 mm/s, in a 0.14 m x 0.14 m bed
# (docs/rft.md). Against rft_coarse (Table 1's contact): penetration 5x stiffer, drag 0.44x.
rft:
  penetration_coefficient: 76.33314636074569
  drag_factor: 0.436253048141196
  grain_material: glass
  lateral_pressure_k: 0.5
  bulk_density_kg_m3: 1476.953125
  grain_diameter_m: 0.008
  provenance: fitted to DEM plate intrusion in the grains of run_lab (sphere, d =
    8 mm, packing 0.591) by studies.rft_calibration on 2026-12-24, git 1a34198
fit:
  relative_rms:
    penetration: 0.21102157625934762
    drag: 0.26336720470561753
  stderr:
    penetration_coefficient: 1.6005213244158696
    drag_factor: 0.012274455672477168
  bed_surface_z_m: 0.07679049542203645
  plate_side_m: 0.048
  depth_m: 0.035
  speed_m_s: 0.02
  footprint_m: 0.14
