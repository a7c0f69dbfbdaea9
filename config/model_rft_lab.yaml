# The model-versus-measurement workflow's fast model of the bulk-calibrated bed: model_rft's
# set-up on run_rft_lab (the RFT medium calibrated on run_lab's DEM bed, rft_lab.yaml), e.g.
#   screw-vehicle-sim model report model_rft_lab --measurements paper --outputs velocity_m_s sinkage_m --fit-screws P6
base: run_rft_lab
overrides:
  rft.interval_s: 0.004
duration_s: 1.5
scale_duration_with_gravity: true
mocap: {}
effects: {}
plugins: []
seeds: 1
