"""The craft: screw and body geometry (rigid-body dynamics and DEM coupling to follow)."""
from .geometry import (SCREW_PRESETS, CraftBodyParams, MarkerParams, MassProperties, OpenMeshWarning,
                       ScrewMount, ScrewParams, body_meshes, craft_layout, export_part, is_watertight,
                       load_part, mass_properties, screw_mesh, screw_preset)

__all__ = ["SCREW_PRESETS", "CraftBodyParams", "MarkerParams", "MassProperties", "OpenMeshWarning",
           "ScrewMount", "ScrewParams", "body_meshes", "craft_layout", "export_part", "is_watertight",
           "load_part", "mass_properties", "screw_mesh", "screw_preset"]
