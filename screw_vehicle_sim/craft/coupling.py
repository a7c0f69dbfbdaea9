"""Two-way coupling of the craft's multi-body model with the DEM, as EDEM + Adams do it.

Every ``coupling_steps`` DEM steps (the coupling interval):
  1. the DEM advances with the craft's meshes moving rigidly at the twist of the last
     rigid-body state (kinematic meshes), and the particles' wrench on every mesh is
     averaged over the interval (an impulse-consistent mean, not a last sample);
  2. the rigid-body step (``rigid_body.step``) takes that mean wrench, the motors' torques
     and gravity over the interval;
  3. the meshes are put at the new poses with the new twists.
This is the explicit staggered scheme of a co-simulation; the interval must stay well below
the craft's own time scales (sinking, spin-up), which a test checks by halving it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..dem.integrate import quat_matrix, quat_multiply
from ..dem.mesh import MeshBody, MeshGeometry
from ..dem.simulation import DemSimulation
from . import rigid_body as rb


@dataclass(frozen=True)
class CraftPart:
    """A mesh of the craft: fixed to the chassis (``rotor=None``; pose relative to the
    craft's centre of mass in the body frame) or to rotor k (pose relative to the rotor's
    joint frame: origin on the axis at the joint point, x along the axis)."""

    name: str
    geometry: MeshGeometry
    material: int
    rotor: int | None = None
    position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


def part_pose(part: CraftPart, state: rb.CraftState, inertia: rb.CraftInertia):
    """World (position, orientation, velocity, angular velocity) of a part's mesh frame."""
    if part.rotor is None:
        frame_x, frame_q, frame_v, frame_w = state.x, state.q, state.v, state.omega
    else:
        frame_x, frame_q, frame_v, frame_w = rb.joint_pose(state, inertia, part.rotor)
    arm = quat_matrix(frame_q) @ np.asarray(part.position_m, float)
    return (frame_x + arm, quat_multiply(frame_q, part.orientation), frame_v + np.cross(frame_w, arm),
            np.asarray(frame_w, float).copy())


MotorTorque = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


class CoupledCraft:
    """The DEM bed and the craft, advanced together by ``step()``.

    ``motor_torque(time_s, phi, phidot) -> (k,)`` gives each motor's torque on its rotor [N m]
    over the coming interval (the drive chain adapter).
    """

    def __init__(self, dem_factory: Callable[[list[MeshBody]], DemSimulation], parts: list[CraftPart],
                 inertia: rb.CraftInertia, state: rb.CraftState, motor_torque: MotorTorque,
                 coupling_steps: int = 10):
        if coupling_steps < 1:
            raise ValueError(f"coupling_steps must be >= 1, got {coupling_steps}")
        self.parts = list(parts)
        self.inertia = inertia
        self.state = state
        self.motor_torque = motor_torque
        self.coupling_steps = coupling_steps
        self.meshes = [MeshBody(p.geometry, p.material, mass_kg=inertia.mass_kg, kinematic=True)
                       for p in self.parts]
        self._place_meshes()
        self.dem = dem_factory(self.meshes)
        self.last_wrench = np.zeros(6)
        self.last_part_force = np.zeros((len(self.parts), 3))  # mean grain force on each part [N]
        self.last_rotor_torque = np.zeros(len(inertia.rotors))
        self.last_motor_torque = np.zeros(len(inertia.rotors))

    @property
    def coupling_interval_s(self) -> float:
        return self.coupling_steps * self.dem.dt

    def _place_meshes(self):
        for part, mesh in zip(self.parts, self.meshes):
            mesh.position, mesh.orientation, mesh.velocity, mesh.angular_velocity = \
                part_pose(part, self.state, self.inertia)

    def _mean_wrench(self):
        """Step the DEM one interval; mean force, torque about the craft's centre of mass
        and axial torque on each rotor, exerted by the particles."""
        n_mesh = len(self.meshes)
        force, torque, own = np.zeros((n_mesh, 3)), np.zeros((n_mesh, 3)), np.zeros((n_mesh, 3))
        for _ in range(self.coupling_steps):
            self.dem.step(1)
            w = self.dem.mesh_wrench  # force, torque about each mesh's own position
            arm = np.array([m.position for m in self.meshes]) - self.state.x
            force += w[:, :3]
            own += w[:, 3:]
            torque += np.cross(arm, w[:, :3])
        n = self.coupling_steps
        R = quat_matrix(self.state.q)
        rotor = np.zeros(len(self.inertia.rotors))
        for k, part in enumerate(self.parts):
            if part.rotor is not None:  # a rotor mesh's position is on its axis
                rotor[part.rotor] += own[k] @ (R @ np.asarray(self.inertia.rotors[part.rotor].axis, float))
        self.last_part_force = force / n
        return force.sum(axis=0) / n, (own + torque).sum(axis=0) / n, rotor / n

    def step(self, n_intervals: int = 1) -> None:
        """Advance ``n_intervals`` coupling intervals."""
        for _ in range(n_intervals):
            t0 = self.state.time_s
            motor = np.asarray(self.motor_torque(t0, self.state.phi, self.state.phidot), float)
            force, torque, rotor = self._mean_wrench()
            self.state = rb.step(self.state, self.inertia, self.coupling_interval_s, force, torque, rotor,
                                 motor, self.dem.gravity)
            self.last_wrench = np.concatenate([force, torque])
            self.last_rotor_torque = rotor
            self.last_motor_torque = motor
            self._place_meshes()
