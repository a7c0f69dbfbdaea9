"""Particle shapes (spheres and rigid multi-sphere clumps), sizes and the body/element arrays.

A *body* is a rigid particle; its *elements* are the spheres that touch things. A single
sphere is a body with one element at its centre. A clump (the paper's glass grain: two
overlapping spheres, aspect ratio 1.1) has several elements at fixed body-frame offsets
from its centre of mass, and principal inertia of the union of its spheres.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.stats import truncnorm


@dataclass(frozen=True)
class ClumpTemplate:
    """Unit-size particle shape: element offsets and radii for volume-equivalent diameter 1.

    Offsets are in the principal frame, relative to the centre of mass; ``volume`` and
    ``inertia_per_mass`` (principal moments / mass) are for that unit size: a particle of
    volume-equivalent diameter d has offsets*d, radii*d, volume*d^3, inertia m*ipm*d^2.
    """

    name: str
    offsets: np.ndarray  # (k, 3)
    radii: np.ndarray  # (k,)
    volume: float
    inertia_per_mass: np.ndarray  # (3,)

    @property
    def is_sphere(self) -> bool:
        return self.radii.shape[0] == 1


def sphere_template() -> ClumpTemplate:
    return ClumpTemplate("sphere", np.zeros((1, 3)), np.array([0.5]), np.pi / 6.0,
                         np.full(3, 0.1))  # I/m = (2/5) r^2 = 0.1 d^2


def union_mass_properties(offsets: np.ndarray, radii: np.ndarray, resolution: int = 96):
    """Volume, centre of volume and inertia tensor per unit mass of a union of spheres.

    Midpoint-rule integration on a regular grid of ``resolution`` cells across the largest
    dimension (deterministic; about 0.5 % on volume at the default resolution, tested
    against a single sphere and two disjoint spheres).
    """
    offsets = np.asarray(offsets, float)
    radii = np.asarray(radii, float)
    lo = (offsets - radii[:, None]).min(axis=0)
    hi = (offsets + radii[:, None]).max(axis=0)
    h = (hi - lo).max() / resolution
    mid = 0.5 * (lo + hi)
    counts = np.ceil((hi - lo) / h).astype(int)
    # cells centred on the bounding box, so a symmetric shape gets a symmetric grid
    axes = [mid[a] + h * (np.arange(counts[a]) - 0.5 * (counts[a] - 1)) for a in range(3)]
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    P = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
    inside = np.zeros(P.shape[0], dtype=bool)
    for c, r in zip(offsets, radii):
        inside |= ((P - c) ** 2).sum(axis=1) <= r * r
    P = P[inside]
    volume = P.shape[0] * h**3
    centre = P.mean(axis=0)
    Q = P - centre
    r2 = (Q**2).sum(axis=1)
    inertia = (np.eye(3) * r2.mean() - (Q[:, :, None] * Q[:, None, :]).mean(axis=0))
    return volume, centre, inertia


def two_sphere_clump(aspect_ratio: float, resolution: int = 96) -> ClumpTemplate:
    """Two equal overlapping spheres whose length / width is ``aspect_ratio`` (>= 1).

    With sphere radius r, the centres are 2 r (AR - 1) apart along x; the template is then
    scaled to volume-equivalent diameter 1.
    """
    if not 1.0 <= aspect_ratio < 2.0:
        raise ValueError(f"particles.aspect_ratio must be in [1, 2), got {aspect_ratio}")
    if aspect_ratio == 1.0:
        return sphere_template()
    r = 0.5
    half = r * (aspect_ratio - 1.0)
    offsets = np.array([[-half, 0.0, 0.0], [half, 0.0, 0.0]])
    radii = np.array([r, r])
    volume, centre, inertia = union_mass_properties(offsets, radii, resolution)
    offsets = offsets - centre
    evals, evecs = np.linalg.eigh(inertia)
    offsets = offsets @ evecs  # principal frame
    d_eq = (6.0 * volume / np.pi) ** (1.0 / 3.0)
    return ClumpTemplate(f"clump2_ar{aspect_ratio:g}", offsets / d_eq, radii / d_eq,
                         volume / d_eq**3, evals / d_eq**2)


def sample_diameters(n: int, mean_m: float, std_m: float, rng: np.random.Generator,
                     truncate_sigma: float = 3.0) -> np.ndarray:
    """Normal(mean, std) diameters truncated at +-truncate_sigma (the paper: 2 mm, 0.1 mm)."""
    if std_m == 0.0:
        return np.full(n, mean_m)
    a = -truncate_sigma
    return truncnorm.rvs(a, truncate_sigma, loc=mean_m, scale=std_m, size=n, random_state=rng)


def random_quaternions(n: int, rng: np.random.Generator) -> np.ndarray:
    """Uniformly random unit quaternions (w, x, y, z) (Shoemake)."""
    u1, u2, u3 = rng.random((3, n))
    a, b = np.sqrt(1 - u1), np.sqrt(u1)
    q = np.stack([a * np.sin(2 * np.pi * u2), a * np.cos(2 * np.pi * u2),
                  b * np.sin(2 * np.pi * u3), b * np.cos(2 * np.pi * u3)], axis=1)
    return q[:, [3, 0, 1, 2]]


PARTICLE_FIELDS = ("x", "v", "w", "q", "L", "mass", "inertia", "is_sphere", "ids", "volume", "elem_start",
                   "e_offset", "e_radius", "e_body", "e_material", "f", "t")


@dataclass
class Particles:
    """Body and element arrays of all particles (SI units). Mutable: the DEM state."""

    x: np.ndarray  # (nb, 3) centre of mass [m]
    v: np.ndarray  # (nb, 3) [m/s]
    w: np.ndarray  # (nb, 3) world angular velocity [rad/s]
    q: np.ndarray  # (nb, 4) orientation (w, x, y, z)
    L: np.ndarray  # (nb, 3) world angular momentum [kg m^2/s] (integrated for clumps)
    mass: np.ndarray  # (nb,) [kg]
    inertia: np.ndarray  # (nb, 3) principal moments [kg m^2]
    is_sphere: np.ndarray  # (nb,) bool
    ids: np.ndarray  # (nb,) stable id, survives spatial sorting
    volume: np.ndarray  # (nb,) [m^3]
    elem_start: np.ndarray  # (nb + 1,)
    e_offset: np.ndarray  # (ne, 3) body-frame offsets [m]
    e_radius: np.ndarray  # (ne,) [m]
    e_body: np.ndarray  # (ne,)
    e_material: np.ndarray  # (ne,)
    f: np.ndarray = field(default=None)  # (nb, 3) force at the current time [N]
    t: np.ndarray = field(default=None)  # (nb, 3) torque about the centre of mass [N m]

    def __post_init__(self):
        if self.f is None:
            self.f = np.zeros_like(self.x)
        if self.t is None:
            self.t = np.zeros_like(self.x)

    @property
    def n_bodies(self) -> int:
        return self.x.shape[0]

    @property
    def n_elements(self) -> int:
        return self.e_radius.shape[0]

    @property
    def inertia_min(self) -> np.ndarray:
        return self.inertia.min(axis=1)

    def permute(self, order: np.ndarray) -> np.ndarray:
        """Reorder bodies by ``order`` (new body k = old body order[k]).

        Elements follow their bodies. Returns the element permutation (new -> old).
        """
        counts = np.diff(self.elem_start)[order]
        new_start = np.zeros_like(self.elem_start)
        np.cumsum(counts, out=new_start[1:])
        # element k of new body b is old element elem_start[order[b]] + (k - new_start[b])
        within = np.arange(new_start[-1]) - np.repeat(new_start[:-1], counts)
        elem_order = np.repeat(self.elem_start[:-1][order], counts) + within
        for name in ("x", "v", "w", "q", "L", "mass", "inertia", "is_sphere", "ids", "volume", "f", "t"):
            setattr(self, name, getattr(self, name)[order])
        self.elem_start = new_start
        for name in ("e_offset", "e_radius", "e_material"):
            setattr(self, name, getattr(self, name)[elem_order])
        self.e_body = np.repeat(np.arange(self.n_bodies), counts)
        return elem_order

    def subset(self, keep) -> "Particles":
        """The bodies where ``keep`` (bool per body) is true, with their elements and ids."""
        keep = np.asarray(keep, bool)
        counts = np.diff(self.elem_start)[keep]
        keep_e = np.repeat(keep, np.diff(self.elem_start))
        start = np.zeros(counts.shape[0] + 1, dtype=np.int64)
        np.cumsum(counts, out=start[1:])
        body = {name: getattr(self, name)[keep] for name in
                ("x", "v", "w", "q", "L", "mass", "inertia", "is_sphere", "ids", "volume", "f", "t")}
        elem = {name: getattr(self, name)[keep_e] for name in ("e_offset", "e_radius", "e_material")}
        return Particles(elem_start=start, e_body=np.repeat(np.arange(counts.shape[0], dtype=np.int64), counts),
                         **body, **elem)

    def kinetic_energy(self) -> float:
        """Translational + rotational kinetic energy [J]."""
        trans = 0.5 * float((self.mass * (self.v**2).sum(axis=1)).sum())
        rot = 0.5 * float((self.inertia[:, 0] * (self.w**2).sum(axis=1))[self.is_sphere].sum())
        if not self.is_sphere.all():
            clumps = ~self.is_sphere
            rot += 0.5 * float((self.w[clumps] * self.L[clumps]).sum())
        return trans + rot


def make_particles(template: ClumpTemplate, diameters: np.ndarray, density: float,
                   positions: np.ndarray, material: int = 0,
                   orientations: np.ndarray | None = None) -> Particles:
    """Bodies of one shape with volume-equivalent ``diameters`` [m] at ``positions``."""
    diameters = np.asarray(diameters, float)
    n = diameters.shape[0]
    if np.any(~np.isfinite(diameters)) or np.any(diameters <= 0):
        bad = diameters[~(diameters > 0)][:1]
        raise ValueError(f"particles.diameter_m must be > 0 and finite, got {bad}")
    if not density > 0:
        raise ValueError(f"material density_kg_m3 must be > 0, got {density}")
    k = template.radii.shape[0]
    volume = template.volume * diameters**3
    mass = density * volume
    inertia = mass[:, None] * template.inertia_per_mass[None, :] * diameters[:, None] ** 2
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)) if orientations is None else np.array(orientations, float)
    e_offset = (template.offsets[None, :, :] * diameters[:, None, None]).reshape(-1, 3)
    e_radius = (template.radii[None, :] * diameters[:, None]).ravel()
    p = Particles(
        x=np.array(positions, float).reshape(n, 3), v=np.zeros((n, 3)), w=np.zeros((n, 3)), q=q,
        L=np.zeros((n, 3)), mass=mass, inertia=inertia, is_sphere=np.full(n, template.is_sphere),
        ids=np.arange(n, dtype=np.int64), volume=volume,
        elem_start=np.arange(0, n * k + 1, k, dtype=np.int64), e_offset=e_offset, e_radius=e_radius,
        e_body=np.repeat(np.arange(n, dtype=np.int64), k),
        e_material=np.full(n * k, material, dtype=np.int64))
    return p


def concatenate(parts: list[Particles]) -> Particles:
    """Join particle sets (ids renumbered in order)."""
    out = {}
    for name in ("x", "v", "w", "q", "L", "mass", "inertia", "is_sphere", "volume", "f", "t",
                 "e_offset", "e_radius", "e_material"):
        out[name] = np.concatenate([getattr(p, name) for p in parts])
    nb = out["x"].shape[0]
    counts = np.concatenate([np.diff(p.elem_start) for p in parts])
    start = np.zeros(nb + 1, dtype=np.int64)
    np.cumsum(counts, out=start[1:])
    return Particles(ids=np.arange(nb, dtype=np.int64), elem_start=start,
                     e_body=np.repeat(np.arange(nb, dtype=np.int64), counts), **out)
