# The paper's Earth campaign (section 2.1): the three screw designs over the rpm range, on the
# coarse DEM configuration. 12 runs of 2.5 s, about 7 min each on one core, two at a time on two
# cores: about 45 minutes. `--base run_rft --results docs/campaigns/paper_rft` runs the same
# design on the RFT terrain in half a minute (docs/campaigns.md).
name: paper_earth
base: run_coarse
factors:
  screw: [P4, P6, P8]
  rpm: [30, 60, 90, 120]   # the paper's P4 runs start at 45 rpm (it stalled at 30); ours try 30 too
seeds: 1
results: campaigns/paper   # shared with paper_gravity: their common runs are run once
