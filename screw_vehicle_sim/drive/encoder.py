"""Quadrature encoder on the motor shaft, counted x4, as integer ticks.

Counts per output revolution = counts per motor revolution (64 for the Pololu 37D) x the exact gear
ratio, which need not be an integer (e.g. 102.08:1 -> 6533.12). The integer count is kept with a
fractional accumulator in [0, 1) so that nothing is lost between steps: the count is always
floor(total angle x CPR / 2 pi), i.e. edges sit at whole counts from the start position.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .slots import ArraySlot


@njit(cache=True)
def count(ticks, fraction, angle_change_rad, counts_per_rev):
    """(ticks, fraction) after an output-shaft rotation: the fraction accumulates the exact
    count, its whole part moves to the ticks (module doc)."""
    acc = fraction + angle_change_rad * counts_per_rev / (2.0 * math.pi)
    whole = math.floor(acc)
    return ticks + whole, acc - whole


class EncoderState:
    """Cumulative signed ticks (as ros_arduino_bridge's ``readEncoder``) and the fraction left:
    named views of one-entry arrays (its own, or entries of a chain's state)."""

    ticks = ArraySlot("_ticks", 0)
    fraction = ArraySlot("_fraction", 0, float)

    def __init__(self, counts_per_rev: float, ticks: int = 0, fraction: float = 0.0, *,
                 ticks_at: np.ndarray | None = None, fraction_at: np.ndarray | None = None):
        self.counts_per_rev = float(counts_per_rev)
        self._ticks = np.array([ticks], np.int64) if ticks_at is None else ticks_at
        self._fraction = np.array([fraction], float) if fraction_at is None else fraction_at

    def advance(self, angle_change_rad: float) -> int:
        """Add an output-shaft rotation; returns the new cumulative tick count."""
        if not math.isfinite(angle_change_rad):
            raise ValueError(f"angle_change_rad: must be finite (got {angle_change_rad!r})")
        self.ticks, self.fraction = count(self.ticks, self.fraction, float(angle_change_rad), self.counts_per_rev)
        return self.ticks

    def angle_rad(self) -> float:
        """Output-shaft angle the count stands for (the firmware's view; resolution 2 pi / CPR)."""
        return ticks_to_rad(self.ticks, self.counts_per_rev)


def ticks_to_rad(ticks: int, counts_per_rev: float) -> float:
    return ticks * 2.0 * math.pi / counts_per_rev
