# Bulk targets of dry soda-lime glass beads, for `python -m screw_vehicle_sim.studies.bulk fit`
# (docs/bulk.md): measured figures, each one determination with a tolerance of one standard
# deviation. The test settings are those of config/materials_lab.yaml's scan (8 mm grains:
# a 1200-grain heap from a tube 12 grains wide; a bed 12 x 12 grains, 10 deep).
name: glass_beads
targets:
  - condition: {test: repose, grains: 1200, tube_diameter: 12}
    output: repose_angle_deg
    value: 23.0
    tolerance: 1.0
    source: "dry glass beads stop at 21 deg and start at 22.2 deg (Pouliquen & Forterre, J. Fluid Mech. 453, 133, 2002); 21-25 deg"
  - condition: {test: packing, footprint: 12, depth: 10}
    output: packing_fraction
    value: 0.61
    tolerance: 0.01
    source: "poured glass beads 0.60, dense 0.637 (Scott & Kilgour, J. Phys. D 2, 863, 1969); 0.59-0.62 poured"
