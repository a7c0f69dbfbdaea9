"""The DEM engine: Hertz-Mindlin particles, planes and meshes, in numba kernels."""
