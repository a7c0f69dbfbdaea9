# The paper's materials (materials.yaml) with glass 100x softer still (70 MPa -> 0.7 MPa): for
# the small DEM configuration of the model-versus-measurement tests (run_dem_small.yaml), not for
# physics claims. The Rayleigh time grows as E^-1/2, so the step is 10x longer; under the craft
# (about 0.3 N a contact on 12 mm grains) the Hertz overlap grows from 0.02 mm to 0.4 mm, 4 % of
# a grain. Friction, rolling friction and restitution, which set the bed's resistance to the
# screws, are the paper's.
materials:
  glass:
    youngs_modulus_pa: 7.0e5
    poisson: 0.24
    density_kg_m3: 2500.0
  abs:
    youngs_modulus_pa: 1.8e9
    poisson: 0.35
    density_kg_m3: 1070.0
interactions:
  - pair: [glass, glass]
    restitution: 0.97
    static_friction: 0.16
    rolling_friction: 2.5e-5
  - pair: [glass, abs]
    restitution: 0.70
    static_friction: 0.174
    rolling_friction: 0.162
