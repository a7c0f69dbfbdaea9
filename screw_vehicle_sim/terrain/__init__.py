"""Terrains the craft can drive on: the DEM bed (``dem.simulation``, coupled through
``craft.coupling.DemTerrain``) and the resistive-force half-space (``terrain.rft``)."""
