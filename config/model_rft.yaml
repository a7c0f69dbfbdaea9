# A model for the model-versus-measurement workflow (screw_vehicle_sim/diagnosis, docs/diagnosis.md):
# the craft on the calibrated RFT terrain (run_rft), fast enough to screen a dozen candidate
# effects over a condition grid in minutes. Coupling interval 4 ms (steady velocity within 1.3 %
# of 2 ms, docs/rft.md) and 1.5 s runs (steady from about 0.3 s; the steady window needs
# 0.5 s + a half-turn, 0.67 s at 45 rpm): about 0.5 s of one core per run.
base: run_rft
overrides:
  rft.interval_s: 0.004
duration_s: 1.5
scale_duration_with_gravity: true
mocap: {}          # the sim_node's OptiTrack defaults: 120 Hz, 0.2 mm jitter, 5 ms latency, 1 % dropouts
effects: {}        # e.g. {tether_drag: {force_n: 0.2}}
plugins: []        # e.g. [my_lab.effects:Bulldozing]
seeds: 1           # RFT is deterministic; the DEM would want several
