"""A bed that travels with the craft: grains behind it are recycled into fresh bed ahead.

A long run on a bed long enough to hold it would cost particles in proportion to the
distance. Instead, when the craft's front comes within ``ahead_m`` of the front wall, a slab
``slab_m`` long is cut from the back of the bed (where the craft has already passed), both end
walls move forward by ``slab_m``, and a slab of undisturbed settled bed (a template cut from the
interior of the freshly prepared bed, at the same gravity) is put in front of the old front
wall. The particle count stays within one slab's worth of where it started, and every contact
spring of the grains that stay is kept (``DemSimulation.exchange_particles``).

The seams are the price: the template is cut with its grains' centres at least one largest
radius inside its faces, so it neither overlaps the wall layer it joins nor the new front
wall; the seam has a loose layer up to one grain wide, which settles under gravity in a few
grain fall times. Keep ``ahead_m`` at several grain diameters so the craft never meets a seam
before it has settled.
"""
from __future__ import annotations

import logging

import numpy as np
from pydantic import Field

from ..config import Params
from ..errors import ConfigError
from .particles import Particles
from .simulation import DemSimulation, box_planes

log = logging.getLogger(__name__)


class MovingWindowParams(Params):
    enabled: bool = False
    ahead_m: float = Field(default=0.03, gt=0.0, le=10.0)  # bed kept ahead of the craft's front
    slab_m: float = Field(default=0.03, gt=0.0, le=10.0)  # length recycled per shift


def _reach(p: Particles) -> float:
    """Largest distance from a body's centre to the far side of one of its elements [m]."""
    return float((np.linalg.norm(p.e_offset, axis=1) + p.e_radius).max())


def template_slab(bed_particles: Particles, box_lo, box_hi, slab_m: float) -> Particles:
    """Grains of the settled bed whose centres lie in the middle slab [a + r, a + slab - r]
    (r the largest element's bounding reach), shifted so the slab starts at x = 0."""
    p = bed_particles
    reach = _reach(p)
    if slab_m <= 2.0 * reach:
        raise ConfigError(f"moving_window.slab_m = {slab_m} m must exceed two grain diameters "
                          f"({2 * reach:.3g} m); allowed ({2 * reach:.3g}, bed length / 3]")
    length = float(box_hi[0] - box_lo[0])
    if slab_m > length / 3.0:
        raise ConfigError(f"moving_window.slab_m = {slab_m} m is more than a third of the bed length "
                          f"({length} m); allowed ({2 * reach:.3g}, {length / 3:.3g}]")
    a = float(box_lo[0]) + 0.5 * (length - slab_m)
    x = p.x[:, 0]
    cut = p.subset((x >= a + reach) & (x <= a + slab_m - reach))
    cut.x[:, 0] -= a
    cut.v[:] = 0.0
    cut.w[:] = 0.0
    cut.L[:] = 0.0
    cut.f[:] = 0.0
    cut.t[:] = 0.0
    return cut


class MovingWindow:
    """Shifts the bed of ``sim`` (whose planes are ``box_planes(box_lo, box_hi, wall)``)."""

    def __init__(self, params: MovingWindowParams, template: Particles | None, box_lo, box_hi,
                 wall_material: int):
        self.params = params
        self.template = template
        self.box_lo = np.asarray(box_lo, float).copy()
        self.box_hi = np.asarray(box_hi, float).copy()
        self.wall_material = wall_material
        self.shifts = 0

    @classmethod
    def from_bed(cls, params: MovingWindowParams, bed_particles: Particles, box_lo, box_hi, wall_material: int):
        template = template_slab(bed_particles, box_lo, box_hi, params.slab_m) if params.enabled else None
        return cls(params, template, box_lo, box_hi, wall_material)

    def planes(self):
        return box_planes(self.box_lo, np.array([self.box_hi[0], self.box_hi[1], np.inf]), self.wall_material)

    def needs_shift(self, front_x_m: float) -> bool:
        return self.params.enabled and front_x_m + self.params.ahead_m > self.box_hi[0]

    def shift(self, sim: DemSimulation, rear_x_m: float) -> None:
        """Recycle one slab; ``rear_x_m`` is the craft's rearmost point, which must stay two
        grain diameters clear of the new rear wall."""
        slab = self.params.slab_m
        new_lo = self.box_lo[0] + slab
        p = sim.particles
        reach = _reach(p)
        if rear_x_m < new_lo + 4.0 * reach:
            raise ConfigError(f"moving_window: the bed is too short for the craft: its rear at {rear_x_m:.4g} m "
                              f"would be within two grain diameters of the new rear wall at {new_lo:.4g} m; "
                              "make bed.length_m longer or moving_window.ahead_m / slab_m smaller")
        old_hi = self.box_hi[0]
        keep = p.x[:, 0] >= new_lo + reach  # no grain may start inside the new rear wall
        added = self.template.subset(np.ones(self.template.n_bodies, bool))
        added.x[:, 0] += old_hi
        self.box_lo[0] = new_lo
        self.box_hi[0] = old_hi + slab
        sim.exchange_particles(keep, added, planes=self.planes())
        self.shifts += 1
        log.info("moving window: shift %d, bed now x in [%.4g, %.4g] m, %d particles (%d recycled)",
                 self.shifts, self.box_lo[0], self.box_hi[0], sim.particles.n_bodies, int((~keep).sum()))
