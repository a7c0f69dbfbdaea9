# The start of the bulk calibration (python -m screw_vehicle_sim.studies.bulk fit, docs/bulk.md):
# run_coarse's 8 mm glass spheres with the paper's Table 1 contact (sliding friction 0.16,
# rolling friction 2.5e-5), the bed poured with Table 1's own sliding friction (with a rolling
# friction of 2.5e-5 the same pour as run_coarse's, as a number the fit can move).
# The sliding friction is held at 0.30 (the effect below), not fitted: the two targets (the
# heap's angle, the bed's packing) cannot fix three parameters; the heap trades sliding against
# rolling friction (23 deg at 0.30 / 0.131 and at 0.50 / 0.107, docs/bulk.md), and 0.30 lies
# within the 0.1-0.5 glass-glass friction measured on beads.
# One seed: a test is one bed's (one heap's) realisation, as uncertain as one determination.
base: run_coarse
overrides:
  bed.settle.settling_friction: 0.16
effects:
  grain_friction: {delta_friction: 0.14}
seeds: 1
