"""The craft assembled: meshes, mass properties and rotor joints from its parameters.

Mass properties come from the meshes: each screw is solid ABS (its printed density, from the
materials table); the chassis (pontoons, electronics box, with the motors, Arduino, Sabertooth
and printed covers inside) has a total mass ``chassis_mass_kg`` spread uniformly over its
boxes. The craft frame of ``geometry`` (origin midway between the screw axes) is moved to the
centre of mass, the frame of the rigid-body model.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import Field

from ..config import Params
from ..dem.params import MaterialTable
from ..drive import DriveParams
from ..drive.motor import reflected_inertia_kg_m2
from .coupling import CraftPart
from .geometry import (CraftBodyParams, MarkerParams, ScrewMount, body_meshes, craft_layout,
                       mass_properties, screw_mesh, screw_preset)
from .rigid_body import CraftInertia, RotorJoint


class ScrewMeshParams(Params):
    """The screws' mesh: how finely they are meshed, and the core the paper does not give
    (``ScrewParams``' fields of the same names; None: the preset's, sized for DEM contact). RFT
    samples each triangle at its centroid and wants finer flights than DEM contact does
    (docs/rft.md "Facets"), so run_rft sets its own."""

    segments_per_turn: int | None = Field(default=None, ge=8, le=720)
    flight_radial_segments: int | None = Field(default=None, ge=1, le=64)
    hub_segments: int | None = Field(default=None, ge=8, le=720)
    # the hub (core) diameter [m]: the preset's 20 mm leaves 15 mm flights, which cut into the
    # bed under the craft's weight; a larger core leaves shorter flights (and a heavier screw)
    hub_diameter_m: float | None = Field(default=None, gt=0.0, le=1.0)


class CraftParams(Params):
    """The simulated craft (values the paper does not give are chosen in the field comments)."""

    screw: Literal["P4", "P6", "P8"] = "P6"
    screw_mesh: ScrewMeshParams = Field(default_factory=ScrewMeshParams)
    body: CraftBodyParams = Field(default_factory=CraftBodyParams)
    markers: MarkerParams = Field(default_factory=MarkerParams)
    screw_material: str = "abs"
    body_material: str = "abs"
    # two Pololu 37D 50:1 gearmotors with encoders (about 0.21 kg each), Arduino Uno (0.025 kg),
    # Sabertooth 2x12 (0.02 kg), printed pontoon covers, box and couplings (about 0.15 kg)
    chassis_mass_kg: float = Field(default=0.62, gt=0.0, le=50.0)
    drive: DriveParams = Field(default_factory=DriveParams)


@dataclass(frozen=True)
class CraftModel:
    """What the coupling needs: parts (relative to the centre of mass), inertia, and where
    things are in the geometry's craft frame."""

    parts: tuple[CraftPart, ...]
    inertia: CraftInertia
    mounts: tuple[ScrewMount, ScrewMount]
    centre_of_mass_m: np.ndarray  # in the geometry's craft frame
    markers_m: np.ndarray  # (3, 3) relative to the centre of mass, body frame
    lowest_point_m: float  # z of the lowest vertex relative to the centre of mass


def _shifted(inertia_cm, mass, offset):
    """Parallel-axis theorem: inertia about a point ``offset`` away from the centre of mass."""
    d = np.asarray(offset, float)
    return inertia_cm + mass * (d @ d * np.eye(3) - np.outer(d, d))


def build_craft(params: CraftParams, table: MaterialTable) -> CraftModel:
    screw = screw_preset(params.screw, **params.screw_mesh.model_dump(exclude_none=True))
    mounts = craft_layout(params.body, screw)
    screw_mat, body_mat = table.index(params.screw_material), table.index(params.body_material)
    screws = [screw_mesh(m.screw, name=f"screw_{m.side}") for m in mounts]
    screw_mp = [mass_properties(g, table.density[screw_mat]) for g in screws]
    boxes = body_meshes(params.body, screw)
    volumes = {k: mass_properties(g, 1.0).volume_m3 for k, g in boxes.items()}
    density = params.chassis_mass_kg / sum(volumes.values())
    box_mp = {k: mass_properties(g, density) for k, g in boxes.items()}

    items = [(mp, m.position_m + mp.center_of_mass_m) for mp, m in zip(screw_mp, mounts)]
    items += [(mp, mp.center_of_mass_m) for mp in box_mp.values()]
    mass = sum(mp.mass_kg for mp, _ in items)
    com = sum(mp.mass_kg * c for mp, c in items) / mass
    locked = sum(_shifted(mp.inertia_kg_m2, mp.mass_kg, c - com) for mp, c in items)

    reflected = reflected_inertia_kg_m2(params.drive.motor)
    rotors = tuple(RotorJoint(tuple(m.axis), tuple(m.position_m - com),
                              float(m.axis @ mp.inertia_kg_m2 @ m.axis), reflected)
                   for m, mp in zip(mounts, screw_mp))
    parts = [CraftPart(g.name, g, screw_mat, rotor=k) for k, g in enumerate(screws)]
    parts += [CraftPart(name, g, body_mat, rotor=None, position_m=tuple(-com)) for name, g in boxes.items()]
    lowest = min(float((g.vertices[:, 2]).min() + m.position_m[2]) for g, m in zip(screws, mounts))
    lowest = min([lowest] + [float(g.vertices[:, 2].min()) for g in boxes.values()]) - com[2]
    return CraftModel(tuple(parts), CraftInertia(mass, locked, rotors), mounts, com,
                      np.asarray(params.markers.positions_m) - com, lowest)
