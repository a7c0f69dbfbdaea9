"""Quadrature encoder on the motor shaft, counted x4, as integer ticks.

Counts per output revolution = counts per motor revolution (64 for the Pololu 37D) x the exact gear
ratio, which need not be an integer (e.g. 102.08:1 -> 6533.12). The integer count is kept with a
fractional accumulator in [0, 1) so that nothing is lost between steps: the count is always
floor(total angle x CPR / 2 pi), i.e. edges sit at whole counts from the start position.
"""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class EncoderState:
    """Cumulative signed ticks (as ros_arduino_bridge's ``readEncoder``) and the fraction left."""

    counts_per_rev: float
    ticks: int = 0
    fraction: float = 0.0

    def advance(self, angle_change_rad: float) -> int:
        """Add an output-shaft rotation; returns the new cumulative tick count."""
        acc = self.fraction + angle_change_rad * self.counts_per_rev / (2.0 * math.pi)
        whole = math.floor(acc)
        self.ticks += whole
        self.fraction = acc - whole
        return self.ticks

    def angle_rad(self) -> float:
        """Output-shaft angle the count stands for (the firmware's view; resolution 2 pi / CPR)."""
        return ticks_to_rad(self.ticks, self.counts_per_rev)


def ticks_to_rad(ticks: int, counts_per_rev: float) -> float:
    return ticks * 2.0 * math.pi / counts_per_rev
