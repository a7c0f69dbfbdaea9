# The craft on the resistive-force terrain calibrated on run_lab's DEM bed (rft_lab.yaml: the
# glass-bead contact of materials_lab.yaml): run_rft's craft, drive chain and protocol on the
# fast model of the calibrated bed, so that the two can be compared run for run (docs/rft.md).
#   screw-vehicle-sim run --config run_rft_lab --screw P6 --rpm 60
materials_file: materials_lab
terrain: rft
rft_file: rft_lab
rft:
  interval_s: 0.002             # as run_rft (docs/rft.md)
craft:
  screw: P6
  screw_mesh:                   # as run_rft: RFT's facets want finer flights (docs/rft.md "Facets")
    segments_per_turn: 32
    flight_radial_segments: 6
    hub_segments: 32
run:
  rpm: 60
  duration_s: 2.5
  gravity: earth
  steady:
    tolerance: 0.1
