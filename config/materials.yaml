# Materials and interactions of the reference paper (shared/reference/paper.md, Table 1).
# SI units. Young's modulus of glass is the paper's reduced value (70 GPa -> 70 MPa); it is
# used as the *material* modulus (E* is formed from both materials), which is what makes the
# paper's 4.84e-6 s exactly 15 % of the Rayleigh time of a 1 mm-radius bead.
materials:
  glass:
    youngs_modulus_pa: 7.0e7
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
