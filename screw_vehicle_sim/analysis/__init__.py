"""The lab's analysis: steady-state detection, velocity, slip (pure functions on time series)."""
