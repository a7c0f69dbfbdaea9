"""The craft's two drive chains as the coupling's motor-torque source.

Each coupling interval every chain reads its screw joint (angle, speed relative to the
chassis), runs the firmware, driver and gearmotor for that interval and returns the joint
torque; its sample (angle, rpm, current, torque, mechanical power) is kept per screw: the latest
always, every one with ``record``.
Set-points are joint rpm with sign (the right, left-handed screw turns at -omega to drive
forward: ``ScrewMount.forward_spin_sign``).
"""
from __future__ import annotations

import numpy as np

from ..drive import DriveParams, DriveSample
from ..drive import chain


class CraftDrives:
    def __init__(self, params: DriveParams, interval_s: float, n_joints: int = 2, record: bool = False):
        self.params = params
        self.interval_s = interval_s
        self.states = [chain.new_state(params) for _ in range(n_joints)]
        self.latest: list[DriveSample | None] = [None] * n_joints
        self.samples: list[list[DriveSample]] | None = [[] for _ in range(n_joints)] if record else None

    def command(self, joint_rpm) -> None:
        """Send each firmware channel its set-point (also the watchdog's keep-alive)."""
        for st, rpm in zip(self.states, joint_rpm):
            chain.command_rpm(self.params, st, float(rpm))

    def __call__(self, time_s: float, phi: np.ndarray, phidot: np.ndarray) -> np.ndarray:
        torques = np.empty(len(self.states))
        for k, st in enumerate(self.states):
            s = chain.step(self.params, st, self.interval_s, float(phi[k]), float(phidot[k]))
            self.latest[k] = s
            if self.samples is not None:
                self.samples[k].append(s)
            torques[k] = s.joint_torque_nm
        return torques
