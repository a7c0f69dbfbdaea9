# The paper's gravity campaign (section 2.3): P6 at lunar and Ceres gravity at the rpm the
# scaling laws pair with the Earth runs (rpm' = sqrt(q) rpm), run time x sqrt(g_earth / g) as the
# paper's time scaling. Pair it with paper_earth (same base) for the scaling-law percentages.
name: paper_gravity
base: run_coarse
factors:
  screw: [P6]
cases:
  - {gravity: moon, rpm: 12}
  - {gravity: moon, rpm: 30}
  - {gravity: moon, rpm: 45}
  - {gravity: ceres, rpm: 5}
  - {gravity: ceres, rpm: 12}
  - {gravity: ceres, rpm: 20}
seeds: 1
