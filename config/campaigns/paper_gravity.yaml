# The paper's gravity campaign (section 2.3): P6 at lunar and Ceres gravity at the rpm the
# scaling laws pair with Earth runs (rpm' = sqrt(q) rpm), run time x sqrt(g_earth / g) (the
# paper's time scaling), beside the Earth runs the predictions come from. Those are paper_earth's
# P6 runs: with the shared results folder they are run once for both. On the coarse DEM the
# Ceres runs are 15 s of simulated time, about 40 minutes each on one core.
name: paper_gravity
base: run_coarse
factors:
  screw: [P6]
cases:
  - {gravity: earth, rpm: 30}
  - {gravity: earth, rpm: 60}
  - {gravity: earth, rpm: 90}
  - {gravity: earth, rpm: 120}
  - {gravity: moon, rpm: 12}
  - {gravity: moon, rpm: 30}
  - {gravity: moon, rpm: 45}
  - {gravity: ceres, rpm: 5}
  - {gravity: ceres, rpm: 12}
  - {gravity: ceres, rpm: 20}
seeds: 1
results: campaigns/paper
