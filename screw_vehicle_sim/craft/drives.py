"""The craft's drive chains as the coupling's motor-torque source.

Each coupling interval every chain reads its screw joint (angle, speed relative to the
chassis), runs the firmware, driver and gearmotor for that interval and returns the joint
torque; its sample (angle, rpm, current, torque, mechanical power) is kept per screw: the latest
always (``last``, a row a screw), every one with ``record``. The chains' state is two arrays, a
row a chain, stepped in one compiled call (``drive.chain.step_chains``).
Set-points are joint rpm with sign (the right, left-handed screw turns at -omega to drive
forward: ``ScrewMount.forward_spin_sign``).
"""
from __future__ import annotations

import numpy as np

from ..drive import DriveParams, DriveSample, DriveState
from ..drive import chain
from ..errors import ConfigError


class CraftDrives:
    def __init__(self, params: DriveParams, interval_s: float, n_joints: int = 2, record: bool = False):
        self.params = params
        self.interval_s = interval_s
        self._interval_ns = chain.step_ns(interval_s)
        self._constants = params.kernel_constants()
        one = chain.new_state(params)
        self.ints = np.tile(one.ints, (n_joints, 1))
        self.floats = np.tile(one.floats, (n_joints, 1))
        # the latest samples, a row a screw (``DriveSample`` fields; NaN before the first step)
        self.last = np.full((n_joints, chain.SAMPLE_FIELDS), np.nan)
        self.samples: list[list[DriveSample]] | None = [[] for _ in range(n_joints)] if record else None

    @property
    def states(self) -> tuple[DriveState, ...]:
        """Each chain's state, as views of the arrays (made anew on each access: the views of a
        craft unpickled from a checkpoint are its own arrays')."""
        return tuple(DriveState(self.params.motor.counts_per_output_rev, ints, floats)
                     for ints, floats in zip(self.ints, self.floats))

    @property
    def stepped(self) -> bool:
        """Whether ``last`` holds samples (the chains have stepped)."""
        return not np.isnan(self.last[0, 0])

    @property
    def latest(self) -> tuple[DriveSample | None, ...]:
        return tuple(DriveSample.of_row(row) if self.stepped else None for row in self.last)

    def command(self, joint_rpm) -> None:
        """Send each firmware channel its set-point (also the watchdog's keep-alive)."""
        for st, rpm in zip(self.states, joint_rpm):
            chain.command_rpm(self.params, st, float(rpm))

    def __call__(self, time_s: float, phi: np.ndarray, phidot: np.ndarray) -> np.ndarray:
        if len(phi) != len(self.ints) or len(phidot) != len(self.ints):
            raise ConfigError(f"phi, phidot: {len(self.ints)} joints expected (got {len(phi)}, {len(phidot)})")
        if not chain.step_chains(self.ints, self.floats, *self._constants, self._interval_ns, self.interval_s,
                                 phi, phidot, self.last):
            raise chain.non_finite_joint(list(phi), list(phidot))
        if self.samples is not None:
            for k, row in enumerate(self.last):
                self.samples[k].append(DriveSample.of_row(row))
        return self.last[:, chain.S_TORQUE].copy()
