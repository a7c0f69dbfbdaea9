"""Granular resistive force theory (RFT): a terrain that costs microseconds, not hours.

The medium is a half-space of bulk density ``rho`` under gravity ``g`` with a flat free surface
at ``surface_z_m``. Every submerged triangle of a mesh (centroid depth ``d`` > 0, outward unit
normal ``n`` of the smooth surface the facets stand for, at the centroid: ``SurfaceElements``;
area ``A``, velocity ``v`` from the mesh's rigid motion) feels a local traction, summed over
the triangles (the superposition of RFT: Li, Zhang & Goldman, Science 2013).

1. Resistance of a leading surface (``n . v > 0``), in its *characteristic plane*: the vertical
   plane that holds ``n`` (3D-RFT's choice, Agarwal, Goldman & Kamrin, PNAS 2023: the force on
   a plate lies, to a good approximation, in the plane of gravity and the plate normal). There
   the plate has attitude ``beta`` and the velocity, projected into the plane, has intrusion
   angle ``gamma``; Li et al.'s generic stress per depth (``generic_alpha``, dimensionless here:
   alpha_z(0, pi/2) = 1 for a horizontal plate pushed straight down) gives

       t = xi * rho * g * d * (|v_p| / |v|) * (-drag_factor * alpha_x e_h + alpha_z e_z)

   ``xi`` is the medium's penetration coefficient (vertical plate pressure over the
   lithostatic pressure rho g d; calibrated against our DEM, ``terrain.calibrate``),
   ``drag_factor`` rescales the horizontal response (calibrated too), ``e_h`` is the horizontal
   direction of the plane, oriented along the in-plane velocity, and ``|v_p| / |v|`` removes
   the part of the motion that slides along the plate (3D-RFT's loss of resistance as the
   velocity turns out of the characteristic plane). This is what gives a screw its thrust: a
   flight face moving sideways pushes grains along its normal, whose horizontal part is axial.
2. Friction: every submerged triangle slides on the grains with Coulomb friction ``mu`` (the
   grain-wall friction of the materials table) under the normal stress of (1) plus the
   lithostatic side pressure ``lateral_pressure_k * rho g d``; it opposes the tangential slip.
   RFT itself is frictional plasticity at the grain scale (Askari & Kamrin, Nat. Mater. 2016);
   this term carries the screws' torque when their faces slide along their own planes.
3. Optional inertial (dynamic RFT, Agarwal et al., PNAS 2021) term on leading faces:
   ``inertial_coefficient * rho * (v . n)^2`` along ``-n``. It is the only rate-dependent term:
   it keeps Froude similarity (at v ~ sqrt(g) it scales as g, like the rest), but at a given
   rpm it grows in weight as gravity falls, where the paper saw the scaling laws fail.

RFT is rate-independent and has no state: a mesh at rest feels nothing. Two regularisations make
it usable in a time-stepped multi-body model, both documented with their parameters:
the traction grows linearly up to the speed ``regularization_speed = regularization_fraction *
sqrt(g * grain_diameter)`` (proportional to sqrt(g), so gravity scaling stays exact), and the
leading-surface rule switches on over ``n . v_hat`` in ``[0, leading_ramp]`` rather than at 0. Each
triangle's force also comes with its Jacobian on the triangle's velocity (forward differences),
summed into a damping matrix per mesh, which the coupling uses for a linearly implicit step
(``craft.coupling``) so that the stiff near-rest response stays stable at millisecond intervals. The free surface stays flat: RFT does not know about the trench the
screws dig or the berm they push (one of the effects the model-versus-measurement workflow can
look for).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numba import njit
from pydantic import Field

from ..config import Params
from ..craft.coupling import TerrainLoad
from ..dem.integrate import quat_matrix

# Li, Zhang & Goldman (2013) generic coefficients, normalised so alpha_z(0, pi/2) = 1
# (their values sum to 1.0 there): alpha_z = A00 + A10 cos 2b + B11 sin(2b + g) + B01 sin g
# + B-11 sin(-2b + g); alpha_x = C11 cos(2b + g) + C01 cos g + C-11 cos(-2b + g) + D10 sin 2b.
A00, A10, B11, B01, BM11 = 0.206, 0.169, 0.212, 0.358, 0.055
C11, C01, CM11, D10 = -0.124, 0.253, 0.007, 0.088


class RftParams(Params):
    """``rft`` of a run configuration: the medium. Uncalibrated defaults unless a calibrated
    medium (``rft_file``, e.g. config/rft_coarse.yaml, see its provenance) or the block sets them."""

    penetration_coefficient: float = Field(default=20.0, gt=0.0, le=1000.0)  # xi (dimensionless)
    drag_factor: float = Field(default=1.0, gt=0.0, le=20.0)  # scales alpha_x
    # grain-screw Coulomb friction; None: the static friction of grain_material on the craft's
    # screw material in the run's materials (RunConfig.rft_medium), so both terrains read one table
    friction: float | None = Field(default=None, ge=0.0, le=2.0)
    grain_material: str = "glass"
    lateral_pressure_k: float = Field(default=0.5, ge=0.0, le=2.0)  # side pressure / rho g d (Jaky: 1 - sin phi)
    bulk_density_kg_m3: float = Field(default=1500.0, gt=0.0, le=20000.0)  # 2500 kg/m^3 glass at packing 0.6
    surface_z_m: float = 0.0
    grain_diameter_m: float = Field(default=0.002, gt=0.0, le=0.1)  # sets the regularisation speed
    regularization_fraction: float = Field(default=0.005, gt=0.0, le=1.0)
    leading_ramp: float = Field(default=0.05, gt=0.0, le=1.0)
    inertial_coefficient: float = Field(default=0.0, ge=0.0, le=10.0)  # dynamic RFT; 0 = off
    interval_s: float = Field(default=2.0e-3, gt=0.0, le=0.01)  # coupling interval of the RFT terrain
    # the damping matrix only conditions the implicit step (a steady state does not depend on
    # it), so it is refreshed every few intervals: 3 of the 4 traction evaluations are its own
    jacobian_every: int = Field(default=4, ge=1, le=100)
    # Newton iterations on the implicit step where the linearisation cannot be trusted (a step
    # that changes some submerged face's velocity by more than the regularisation speed and by
    # more than ``newton_trigger`` of the mesh's largest face speed: a craft coming to rest,
    # docs/rft.md "At rest"; ``RftTerrain.linearisation_fails``), to a quarter of the
    # regularisation speed; 0: the linearly implicit step alone
    newton_iterations: int = Field(default=6, ge=0, le=50)
    newton_trigger: float = Field(default=0.25, gt=0.0, le=10.0)
    # neighbouring facets within this angle are one smooth surface: each triangle takes the
    # smooth normal at its centroid (``SurfaceElements``); 0: the facets' own normals. Above the
    # 22.5 deg of a 16-gon, below the 90 deg of a box's or a flight's edges.
    crease_deg: float = Field(default=30.0, ge=0.0, lt=90.0)
    provenance: str = "Li et al. 2013 generic shape, uncalibrated defaults"

    def regularization_speed(self, gravity_m_s2: float) -> float:
        return self.regularization_fraction * math.sqrt(gravity_m_s2 * self.grain_diameter_m)


@njit(cache=True, inline="always", fastmath=True)
def generic_alpha_cs(c2b, s2b, cg, sg):
    """``generic_alpha`` from cos 2 beta, sin 2 beta, cos gamma, sin gamma (no trigonometry:
    the kernels have them as ratios of vector components)."""
    az = A00 + A10 * c2b + B11 * (s2b * cg + c2b * sg) + B01 * sg + BM11 * (sg * c2b - cg * s2b)
    ax = C11 * (c2b * cg - s2b * sg) + C01 * cg + CM11 * (cg * c2b + sg * s2b) + D10 * s2b
    return ax, az


@njit(cache=True)
def generic_alpha(beta, gamma):
    """Li et al.'s generic (alpha_x, alpha_z) for plate attitude ``beta`` and intrusion angle
    ``gamma`` (both in [-pi/2, pi/2]; gamma > 0 moving down), normalised to alpha_z(0, pi/2) = 1.
    Positive alpha_x resists the horizontal motion; positive alpha_z pushes up."""
    return generic_alpha_cs(math.cos(2.0 * beta), math.sin(2.0 * beta), math.cos(gamma), math.sin(gamma))


@njit(cache=True, inline="always", fastmath=True)
def element_traction(d, nx, ny, nz, a, vx, vy, vz, rho_g, xi, drag_factor, friction, side_k, v_reg, ramp,
                     inertial_rho):
    """Force [N] on one submerged triangle (depth d > 0, unit normal n, area a, velocity v) (module doc)."""
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    if speed < 1e-15:
        return 0.0, 0.0, 0.0
    lithostatic = rho_g * d
    reg = min(1.0, speed / v_reg)
    cos_lead = (nx * vx + ny * vy + nz * vz) / speed
    fx = fy = fz = 0.0
    sn = 0.0  # compressive normal stress of the resistance [Pa]
    if cos_lead > 0.0:
        lead = min(1.0, cos_lead / ramp)
        # characteristic plane: vertical, through n; e_r its horizontal unit vector
        nh = math.sqrt(nx * nx + ny * ny)
        if nh > 1e-9:
            rx, ry = nx / nh, ny / nh
        else:  # a horizontal face: the plane of the horizontal velocity
            vh = math.sqrt(vx * vx + vy * vy)
            rx, ry = (vx / vh, vy / vh) if vh > 1e-15 else (1.0, 0.0)
        vr = vx * rx + vy * ry  # in-plane velocity (vr, vz)
        vp = math.sqrt(vr * vr + vz * vz)
        if vp > 1e-15:
            sgn = 1.0 if vr >= 0.0 else -1.0  # e_h = sgn e_r: the in-plane velocity's horizontal sense
            # the plate's attitude: tan beta = -n_h / n_z (the normal's in-plane components)
            n_h = sgn * (nx * rx + ny * ry)
            nn = n_h * n_h + nz * nz
            # intrusion angle: gamma = atan2(-v_z, |v_r|)
            ax, az = generic_alpha_cs((nz * nz - n_h * n_h) / nn, -2.0 * n_h * nz / nn, abs(vr) / vp, -vz / vp)
            w = xi * lithostatic * a * (vp / speed) * lead * reg
            fh = -drag_factor * ax * w * sgn
            fx, fy, fz = fh * rx, fh * ry, az * w
            sn = max(0.0, -(fx * nx + fy * ny + fz * nz)) / a
        if inertial_rho > 0.0:
            vn = cos_lead * speed
            fi = inertial_rho * vn * vn * a * lead
            fx -= fi * nx
            fy -= fi * ny
            fz -= fi * nz
            sn += fi / a
    # friction against the tangential slip
    vn = cos_lead * speed
    tx, ty, tz = vx - vn * nx, vy - vn * ny, vz - vn * nz
    vt = math.sqrt(tx * tx + ty * ty + tz * tz)
    if vt > 1e-15 and friction > 0.0:
        ff = friction * (sn + side_k * lithostatic) * a * min(1.0, vt / v_reg) / vt
        fx -= ff * tx
        fy -= ff * ty
        fz -= ff * tz
    return fx, fy, fz


@njit(cache=True, fastmath=True)
def triangle_tractions(c, n, area, vel, surface_z, rho_g, xi, drag_factor, friction, side_k,
                       v_reg, ramp, inertial_rho, force, jacobian, with_jacobian):
    """Force (n, 3) [N] on every triangle and, if ``with_jacobian``, its Jacobian d force /
    d velocity (n, 3, 3) [N s/m] (forward differences; module doc). ``rho_g`` = rho g [Pa/m];
    ``inertial_rho`` = coefficient x rho [kg/m^3]."""
    for i in range(c.shape[0]):
        for k in range(3):
            force[i, k] = 0.0
            for j in range(3):
                jacobian[i, k, j] = 0.0
        d = surface_z - c[i, 2]
        if d <= 0.0:
            continue
        vx, vy, vz = vel[i, 0], vel[i, 1], vel[i, 2]
        nx, ny, nz = n[i, 0], n[i, 1], n[i, 2]
        a = area[i]
        f0 = element_traction(d, nx, ny, nz, a, vx, vy, vz, rho_g, xi, drag_factor, friction, side_k, v_reg,
                              ramp, inertial_rho)
        force[i, 0], force[i, 1], force[i, 2] = f0
        if not with_jacobian:
            continue
        # a step well inside the regularisation and ramp widths, so their slopes are seen
        h = 1e-3 * ramp * max(math.sqrt(vx * vx + vy * vy + vz * vz), v_reg)
        for j in range(3):
            f1 = element_traction(d, nx, ny, nz, a, vx + (h if j == 0 else 0.0), vy + (h if j == 1 else 0.0),
                                  vz + (h if j == 2 else 0.0), rho_g, xi, drag_factor, friction, side_k, v_reg,
                                  ramp, inertial_rho)
            jacobian[i, 0, j] = (f1[0] - f0[0]) / h
            jacobian[i, 1, j] = (f1[1] - f0[1]) / h
            jacobian[i, 2, j] = (f1[2] - f0[2]) / h


@njit(cache=True, fastmath=True)
def mesh_load(c_body, n_body, area, R, pos, vel, omega, surface_z, rho_g, xi, drag_factor, friction,
              side_k, v_reg, ramp, inertial_rho, c, n, v, force, jacobian, with_jacobian):
    """One rigid mesh: world centroids/normals/velocities from its pose and twist, the
    triangle forces, then the wrench about ``pos`` (6,) and its Jacobian on the twist as a
    damping matrix D = -d wrench / d twist (6, 6) = sum_i J_i^T (-K_i) J_i with J_i = [I, -[r_i]x]
    (twist = velocity at ``pos``, angular velocity; K_i the triangle's d force / d velocity;
    zero unless ``with_jacobian``)."""
    m = c_body.shape[0]
    for i in range(m):
        for k in range(3):
            c[i, k] = R[k, 0] * c_body[i, 0] + R[k, 1] * c_body[i, 1] + R[k, 2] * c_body[i, 2] + pos[k]
            n[i, k] = R[k, 0] * n_body[i, 0] + R[k, 1] * n_body[i, 1] + R[k, 2] * n_body[i, 2]
        rx, ry, rz = c[i, 0] - pos[0], c[i, 1] - pos[1], c[i, 2] - pos[2]
        v[i, 0] = vel[0] + omega[1] * rz - omega[2] * ry
        v[i, 1] = vel[1] + omega[2] * rx - omega[0] * rz
        v[i, 2] = vel[2] + omega[0] * ry - omega[1] * rx
    triangle_tractions(c, n, area, v, surface_z, rho_g, xi, drag_factor, friction, side_k, v_reg, ramp,
                       inertial_rho, force, jacobian, with_jacobian)
    wrench = np.zeros(6)
    D = np.zeros((6, 6))
    S = np.zeros((3, 3))
    KS = np.zeros((3, 3))
    SK = np.zeros((3, 3))
    submerged = 0
    for i in range(m):
        if c[i, 2] >= surface_z:
            continue
        submerged += 1
        fx, fy, fz = force[i, 0], force[i, 1], force[i, 2]
        rx, ry, rz = c[i, 0] - pos[0], c[i, 1] - pos[1], c[i, 2] - pos[2]
        wrench[0] += fx
        wrench[1] += fy
        wrench[2] += fz
        wrench[3] += ry * fz - rz * fy
        wrench[4] += rz * fx - rx * fz
        wrench[5] += rx * fy - ry * fx
        if not with_jacobian:
            continue
        # D_vv = -K, D_vw = K S, D_wv = -S K, D_ww = S K S with S = [r]x (no allocation: per triangle)
        S[0, 1], S[0, 2], S[1, 0], S[1, 2], S[2, 0], S[2, 1] = -rz, ry, rz, -rx, -ry, rx
        for a_ in range(3):
            for b_ in range(3):
                ks = 0.0
                sk = 0.0
                for k in range(3):
                    ks += jacobian[i, a_, k] * S[k, b_]
                    sk += S[a_, k] * jacobian[i, k, b_]
                KS[a_, b_] = ks
                SK[a_, b_] = sk
        for a_ in range(3):
            for b_ in range(3):
                sks = 0.0
                for k in range(3):
                    sks += SK[a_, k] * S[k, b_]
                D[a_, b_] -= jacobian[i, a_, b_]
                D[a_, 3 + b_] += KS[a_, b_]
                D[3 + a_, b_] -= SK[a_, b_]
                D[3 + a_, 3 + b_] += sks
    return wrench, D, submerged


@njit(cache=True)
def step_leaves_linear_range(c, v, rows, pos, twist_change, reach, submerged, surface_z, v_reg, trigger):
    """Whether, on some submerged mesh k (triangles ``rows[k]:rows[k + 1]`` of the world centroids
    ``c`` and velocities ``v``; mesh position ``pos[k]``), a twist change ``twist_change[k]`` =
    (dv, domega) changes some submerged triangle's velocity, |dv + domega x (c_i - pos)|, by more
    than ``v_reg`` and more than ``trigger`` x the mesh's largest submerged triangle speed
    (``RftTerrain.linearisation_fails``). The bound |dv| + |domega| ``reach[k]`` settles most meshes
    without their triangles (nine intervals in ten of a driven run)."""
    for k in range(pos.shape[0]):
        if submerged[k] == 0:
            continue
        d = twist_change[k]
        if math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) \
                + math.sqrt(d[3] * d[3] + d[4] * d[4] + d[5] * d[5]) * reach[k] <= v_reg:
            continue
        change = 0.0
        speed = 0.0
        for i in range(rows[k], rows[k + 1]):
            if c[i, 2] >= surface_z:
                continue
            rx, ry, rz = c[i, 0] - pos[k, 0], c[i, 1] - pos[k, 1], c[i, 2] - pos[k, 2]
            wx = d[0] + d[4] * rz - d[5] * ry
            wy = d[1] + d[5] * rx - d[3] * rz
            wz = d[2] + d[3] * ry - d[4] * rx
            change = max(change, wx * wx + wy * wy + wz * wz)
            speed = max(speed, v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2])
        if math.sqrt(change) > v_reg and math.sqrt(change) > trigger * math.sqrt(speed):
            return True
    return False


@njit(cache=True)
def smooth_centroid_normals(faces, face_normal, corner_angle, order, starts, cos_crease):
    """The surface normal at each triangle's centroid on the smooth surface the facets stand
    for: the mean of its three corner normals, each the angle-weighted mean of the normals of
    the faces around that corner's vertex that lie within the crease angle of this face's own
    (``cos_crease``: cosine of it; sharper edges stay sharp). ``order``: the corners (face * 3 +
    k) sorted by vertex, ``starts``: where each vertex's corners begin in it (CSR)."""
    m = faces.shape[0]
    out = np.zeros((m, 3))
    for f in range(m):
        for k in range(3):
            v = faces[f, k]
            cx = cy = cz = 0.0
            for i in range(starts[v], starts[v + 1]):
                g = order[i] // 3
                d = (face_normal[g, 0] * face_normal[f, 0] + face_normal[g, 1] * face_normal[f, 1]
                     + face_normal[g, 2] * face_normal[f, 2])
                if d >= cos_crease:
                    w = corner_angle[g, order[i] % 3]
                    cx += w * face_normal[g, 0]
                    cy += w * face_normal[g, 1]
                    cz += w * face_normal[g, 2]
            norm = math.sqrt(cx * cx + cy * cy + cz * cz)
            out[f, 0] += cx / norm
            out[f, 1] += cy / norm
            out[f, 2] += cz / norm
        norm = math.sqrt(out[f, 0] ** 2 + out[f, 1] ** 2 + out[f, 2] ** 2)
        out[f] /= norm
    return out


@dataclass(frozen=True)
class SurfaceElements:
    """A mesh's triangles in its body frame: centroids, outward unit normals, areas.

    The normal is the smooth surface's at the centroid (``smooth_centroid_normals``), not the
    facet's, wherever neighbouring facets meet at less than ``crease_deg``: RFT's stress turns
    on the angle between normal and velocity, and a faceted body of revolution spinning about
    its axis would otherwise plough grains with every facet's leading half (a 48-gon hub's
    facets lean 3.75 deg into their motion at their edges, and one-sided RFT sums only the
    leading halves), a drag that falls only as 1 / segments: docs/rft.md "Facets"."""

    centroid_m: np.ndarray
    normal: np.ndarray
    area_m2: np.ndarray

    @classmethod
    def of(cls, vertices, faces, crease_deg: float = 0.0) -> "SurfaceElements":
        """``crease_deg`` 0: the facets' own normals."""
        faces = np.asarray(faces, np.int64)
        v = np.asarray(vertices, float)[faces]
        cross = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        double_area = np.linalg.norm(cross, axis=1)
        keep = double_area > 0.0
        faces, v, normal = faces[keep], v[keep], cross[keep] / double_area[keep, None]
        if crease_deg > 0.0:
            angle = np.empty(faces.shape)  # each triangle's interior angle at each corner
            for k in range(3):
                a, b = v[:, (k + 1) % 3] - v[:, k], v[:, (k + 2) % 3] - v[:, k]
                cos = np.einsum("ij,ij->i", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
                angle[:, k] = np.arccos(np.clip(cos, -1.0, 1.0))
            order = np.argsort(faces.ravel(), kind="stable")
            starts = np.searchsorted(faces.ravel()[order], np.arange(len(vertices) + 1))
            normal = smooth_centroid_normals(faces, np.ascontiguousarray(normal), angle, order, starts,
                                             math.cos(math.radians(crease_deg)))
        return cls(np.ascontiguousarray(v.mean(axis=1)), np.ascontiguousarray(normal),
                   np.ascontiguousarray(0.5 * double_area[keep]))


class RftTerrain:
    """The RFT half-space as a coupling terrain (``craft.coupling.Terrain``): each ``advance``
    evaluates the tractions on every mesh at its current pose and twist and returns the wrench
    and its damping matrix (-d wrench / d twist); the meshes are then moved by the coupling."""

    def __init__(self, params: RftParams, meshes, gravity_m_s2):
        self.params = params
        self.gravity = np.asarray(gravity_m_s2, float)
        # the stresses scale with the weight of the grains above a depth: gravity's component
        # normal to the surface (all of it on a level bed)
        self.g = float(-self.gravity[2])
        if not self.g > 0.0:
            raise ValueError("terrain.rft: gravity must point into the bed (RFT stresses scale with rho g)")
        if params.friction is None:
            raise ValueError("terrain.rft.friction: unresolved (RunConfig.rft_medium takes it from the materials)")
        self.interval_s = params.interval_s
        self.elements = [SurfaceElements.of(m.geometry.vertices, m.geometry.faces, params.crease_deg) for m in meshes]
        # the world centroids and velocities of all meshes' triangles in one array each (each mesh
        # works in its rows), so ``linearisation_fails`` reads them in one kernel call
        counts = [len(e.area_m2) for e in self.elements]
        self._centroids, self._velocities = np.empty((sum(counts), 3)), np.empty((sum(counts), 3))
        self._rows = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self._reach_m = np.array([np.linalg.norm(e.centroid_m, axis=1).max(initial=0.0) for e in self.elements])
        self._work = [(self._centroids[a:b], np.empty((b - a, 3)), self._velocities[a:b], np.empty((b - a, 3)),
                       np.empty((b - a, 3, 3))) for a, b in zip(self._rows[:-1], self._rows[1:])]
        self.n_submerged = np.zeros(len(meshes), int)
        self.newton_iterations = params.newton_iterations
        self.newton_tolerance_m_s = 0.25 * params.regularization_speed(self.g)
        self._damping = np.zeros((len(meshes), 6, 6))
        self._calls = 0  # intervals advanced
        self.wall_s = 0.0  # spent in ``loads`` (the benchmark's terrain share)

    def _constants(self):
        p = self.params
        return (p.surface_z_m, p.bulk_density_kg_m3 * self.g, p.penetration_coefficient, p.drag_factor,
                p.friction, p.lateral_pressure_k, p.regularization_speed(self.g), p.leading_ramp,
                p.inertial_coefficient * p.bulk_density_kg_m3)

    def loads(self, meshes, with_jacobian: bool = True, twists=None) -> tuple[np.ndarray, np.ndarray]:
        """Wrench (n, 6) about each mesh's position now, and the damping matrices (n, 6, 6):
        computed now if ``with_jacobian`` (three more traction evaluations per triangle), else
        the last ones computed (a read-only view). ``twists`` (n, 6): evaluate at these (velocity
        at the mesh's position, angular velocity) instead of the meshes' own, at their poses now
        (the coupling's Newton iteration)."""
        t0 = time.perf_counter()
        consts = self._constants()
        wrench = np.zeros((len(meshes), 6))
        for k, (mesh, el, work) in enumerate(zip(meshes, self.elements, self._work)):
            if twists is None:
                vel, omega = np.asarray(mesh.velocity, float), np.asarray(mesh.angular_velocity, float)
            else:
                vel, omega = np.ascontiguousarray(twists[k, :3]), np.ascontiguousarray(twists[k, 3:])
            w, D, sub = mesh_load(el.centroid_m, el.normal, el.area_m2, quat_matrix(mesh.orientation),
                                  np.asarray(mesh.position, float), vel, omega, *consts, *work, with_jacobian)
            wrench[k], self.n_submerged[k] = w, sub
            if with_jacobian:
                self._damping[k] = D
        self.wall_s += time.perf_counter() - t0
        damping = self._damping.view()
        damping.flags.writeable = False
        return wrench, damping

    def linearisation_fails(self, meshes, twist_change) -> bool:
        """Whether a step changing the meshes' twists by ``twist_change`` (n, 6) leaves the range
        where the damping matrix describes the tractions: on some submerged triangle the change
        of velocity exceeds both the regularisation speed (beyond which the law is
        rate-independent) and ``newton_trigger`` of the mesh's largest submerged triangle speed
        now (the law is one-sided: a face that reverses stops leading). At the meshes' poses of
        the last ``loads``."""
        return step_leaves_linear_range(self._centroids, self._velocities, self._rows,
                                        np.array([m.position for m in meshes], float),
                                        np.ascontiguousarray(twist_change, float), self._reach_m, self.n_submerged,
                                        self.params.surface_z_m, self.params.regularization_speed(self.g),
                                        self.params.newton_trigger)

    def advance(self, meshes) -> TerrainLoad:
        """One coupling interval: the Jacobian is refreshed every ``jacobian_every`` intervals."""
        fresh = self._calls % self.params.jacobian_every == 0
        self._calls += 1
        wrench, damping = self.loads(meshes, with_jacobian=fresh)
        return TerrainLoad(wrench, damping, damping_fresh=fresh)
