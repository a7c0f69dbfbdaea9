# What the lab saw of its craft at rest, to judge a bulk calibration (never fitted on):
# "The glass beads bore the weight of the craft and it did not sink while stationary" (paper,
# section 2.1). As a measurement: no sinkage, within 5 mm at two standard deviations.
name: lab_at_rest
targets:
  - condition: {test: craft_at_rest, screw: P6, duration_s: 1.0}
    output: sinkage_m
    value: 0.0
    tolerance: 0.0025
    source: "paper section 2.1: did not sink while stationary"
