"""The strip sheet: rigid strips hinged along the travel direction (one sheet model: its
builder, `StripSheet.add_to`, and its reader, `StripSheet`)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import NDArray

from twin.config import Scenario
from twin.core.model_files import BOX_BITS, SUPPORT_BITS
from twin.plants.mujoco.names import (
    SHEET_JOINT,
    resolve_id,
    strip_body,
    strip_geom,
    strip_hinge,
    strip_support,
)
from twin.plants.mujoco.sheets.layout import (
    arch_angles,
    cross,
    hinge_armature,
    hinge_stiffness,
    missing,
    reference_point_local,
    sheet_layout,
    yaw_of,
)

FloatArray = NDArray[np.float64]


def _to_local(xmat: FloatArray, offset: FloatArray) -> FloatArray:
    """R^T offset for rows of xmat (..., 9) and offsets (..., 3), the sums written out (not
    BLAS's or einsum's order: `twin.plants.mujoco.compiled` computes the same to the bit)."""
    m, (x, y, z) = xmat, np.moveaxis(offset, -1, 0)
    return np.stack([m[..., 0] * x + m[..., 3] * y + m[..., 6] * z,
                     m[..., 1] * x + m[..., 4] * y + m[..., 7] * z,
                     m[..., 2] * x + m[..., 5] * y + m[..., 8] * z], axis=-1)  # fmt: skip


class StripSheet:
    """The chain of rigid strips hinged about the travel direction."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, scenario: Scenario) -> None:
        self.model, self.data, self.scenario = model, data, scenario
        sh = scenario.sheet
        self.n = sh.n_strips
        self.width = sh.width_m / sh.n_strips
        self.half_length = sh.length_m / 2.0
        body, geom = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_GEOM
        self.bodies = np.array([resolve_id(model, body, strip_body(i)) for i in range(self.n)])
        geoms = [resolve_id(model, geom, strip_geom(i)) for i in range(self.n)]
        self.is_sheet_geom = np.zeros(model.ngeom, dtype=bool)
        self.is_sheet_geom[geoms] = True
        joint = resolve_id(model, mujoco.mjtObj.mjOBJ_JOINT, SHEET_JOINT)
        self.root_dof = int(model.jnt_dofadr[joint])
        self.c_local = reference_point_local(scenario)
        self._vel6 = np.zeros(6)
        self._hints: dict[float, int] = {}  # nip x -> the strip found under it last

    def set_velocity(self, vx: float, vy: float) -> None:
        """The whole sheet translating at (vx, vy) (free joint: world linear velocity first)."""
        self.data.qvel[self.root_dof : self.root_dof + 2] = vx, vy

    def point_velocity(self, body: int, point: FloatArray) -> FloatArray:
        mujoco.mj_objectVelocity(
            self.model, self.data, mujoco.mjtObj.mjOBJ_BODY, body, self._vel6, 0
        )
        return self._vel6[3:] + cross(self._vel6[:3], point - self.data.xpos[body])

    def pose(self) -> tuple[FloatArray, float, FloatArray, float]:
        """(C in world, phi, C's velocity, phidot) from the root strip."""
        d, root = self.data, self.bodies[0]
        m, (c0, c1, c2) = d.xmat[root], self.c_local.tolist()
        # R c_local written out (not BLAS's order: `twin.plants.mujoco.compiled` agrees to the bit).
        c = d.xpos[root] + np.array([m[0] * c0 + m[1] * c1 + m[2] * c2,
                                     m[3] * c0 + m[4] * c1 + m[5] * c2,
                                     m[6] * c0 + m[7] * c1 + m[8] * c2])  # fmt: skip
        v = self.point_velocity(root, c)
        return c, yaw_of(d.xquat[root]), v, float(self._vel6[2])

    def _inside(self, i: int, point: FloatArray) -> FloatArray | None:
        """The point in strip i's frame if it lies over that strip, else None."""
        body = self.bodies[i]
        local = _to_local(self.data.xmat[body], point - self.data.xpos[body])
        if abs(local[0]) <= self.width / 2.0 and abs(local[1]) <= self.half_length:
            return local
        return None

    def _locate(self, point: FloatArray) -> tuple[int, FloatArray]:
        """The strip under the point, and the point in its frame. A nip moves across strips
        by at most one between control periods, so the strip found last time for this
        point, and its neighbours, are tried before a search of all strips."""
        key = round(float(point[0]), 3)  # which nip: they sit 2b apart
        hint = self._hints.get(key)
        if hint is not None:
            for i in (hint, hint - 1, hint + 1):
                if 0 <= i < self.n:
                    local = self._inside(i, point)
                    if local is not None:
                        self._hints[key] = i
                        return i, local
        d = self.data
        local_all = _to_local(d.xmat[self.bodies], point - d.xpos[self.bodies])  # (n, 3)
        hits = np.flatnonzero(
            (np.abs(local_all[:, 0]) <= self.width / 2.0)
            & (np.abs(local_all[:, 1]) <= self.half_length)
        )
        if hits.size == 0:
            raise missing(point, float(d.time))
        self._hints[key] = int(hits[0])
        return int(hits[0]), local_all[int(hits[0])]

    def material_at(self, point: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(u, v) of the sheet under the world point, and that material point's velocity."""
        i, local = self._locate(point)
        uv = np.array([(i + 0.5) * self.width + local[0], local[1]])
        return uv, self.point_velocity(int(self.bodies[i]), point)

    def top_at(self, point: FloatArray) -> float:
        """Height of the sheet's top surface under the world point."""
        i, local = self._locate(point)
        body = self.bodies[i]
        top = self.data.xpos[body] + self.data.xmat[body].reshape(3, 3) @ np.array(
            [local[0], local[1], self.scenario.sheet.thickness_m / 2.0]
        )
        return float(top[2])

    def edge_x(self, side: str, y_m: float) -> float:
        """World x of the sheet's `side` edge (the edge strip's outer edge) where it crosses
        world y = y_m; NaN where it does not (`twin.plants.sensing.SheetGeometry`)."""
        i, sign = (0, -1.0) if side == "left" else (self.n - 1, 1.0)
        body, half = self.bodies[i], sign * self.width / 2.0
        pos, m = self.data.xpos[body], self.data.xmat[body]
        t = (y_m - pos[1] - m[3] * half) / m[4]  # along the strip to the line
        if not abs(t) <= self.half_length:
            return math.nan
        return float(pos[0] + m[0] * half + m[1] * t)

    def lead_past(self, x_m: float, y_m: float) -> float:
        """How far the strips' leading ends are past world y = y_m at world x = x_m (negative
        before they arrive); NaN where no strip's end spans x_m."""
        d, hl = self.data, self.half_length
        pos, m = d.xpos[self.bodies], d.xmat[self.bodies]
        u = (x_m - pos[:, 0] - m[:, 1] * hl) / m[:, 0]  # across each strip's leading end
        hits = np.flatnonzero(np.abs(u) <= self.width / 2.0)
        if hits.size == 0:
            return math.nan
        i = int(hits[0])
        return float(pos[i, 1] + m[i, 3] * u[i] + m[i, 4] * hl - y_m)

    def height_at(self, x_m: float) -> float:
        """The top face's height at world (x_m, 0) above a flat sheet's (0 where no strip)."""
        point = np.array([x_m, 0.0, 0.0])
        local_all = _to_local(self.data.xmat[self.bodies], point - self.data.xpos[self.bodies])
        over = (np.abs(local_all[:, 0]) <= self.width / 2.0) & (
            np.abs(local_all[:, 1]) <= self.half_length
        )
        if not over.any():
            return 0.0
        return self.top_at(point) - self.scenario.sheet.thickness_m

    def touches(self, contact: mujoco.MjContact) -> NDArray[np.bool_]:
        """(ncon,) which of the data's contacts involve a strip's box."""
        return np.asarray(self.is_sheet_geom[contact.geom].any(axis=1))

    def section(self) -> FloatArray:
        """(n + 1, 3) the sheet's cross-section along the nip line (world y = 0): each strip's
        two edges where they cross it, left to right (for the 3-D views)."""
        d = self.data
        rot = d.xmat[self.bodies].reshape(-1, 3, 3)
        pos = d.xpos[self.bodies]
        # Along each strip's long axis (its y) to where it crosses world y = 0.
        s = -pos[:, 1] / rot[:, 1, 1]
        centre = pos + rot[:, :, 1] * s[:, None]
        left = centre - rot[:, :, 0] * (self.width / 2.0)
        right = centre + rot[:, :, 0] * (self.width / 2.0)
        return np.vstack([left[:1], right])

    def buckle_height(self) -> float:
        """Highest strip centre between the nips above the platen-level sheet, m."""
        d, b = self.data, self.scenario.mechanism.nip_half_span_m
        xs = d.xpos[self.bodies, 0]
        zs = d.xpos[self.bodies, 2] - self.scenario.sheet.thickness_m / 2.0
        inside = np.abs(xs) < b
        return float(zs[inside].max()) if inside.any() else 0.0

    def apply_load(self, force_n: FloatArray) -> None:
        """A steady in-plane force (2,) on the sheet whose resultant acts at the middle of the
        nip line (world origin), so that it turns nothing: shared evenly by the strips, each
        with the torque that moves its share from its centre of mass to the nip line."""
        d = self.data
        share = force_n / self.n
        com = d.xipos[self.bodies]  # (n, 3)
        d.xfrc_applied[self.bodies, :] = 0.0
        d.xfrc_applied[self.bodies, 0:2] = share
        # r x F of the share at the strip's COM, cancelled: the resultant passes the origin.
        d.xfrc_applied[self.bodies, 5] = -(com[:, 0] * share[1] - com[:, 1] * share[0])

    def apply_drag(self, drag_n: float) -> None:
        """A force opposing each strip's motion in the plane, drag_n in all."""
        d = self.data
        for body in self.bodies:
            mujoco.mj_objectVelocity(self.model, d, mujoco.mjtObj.mjOBJ_BODY, body, self._vel6, 0)
            v = self._vel6[3:5]
            speed = math.sqrt(v[0] * v[0] + v[1] * v[1])
            d.xfrc_applied[body, :] = 0.0
            if speed > 1e-9:
                d.xfrc_applied[body, 0:2] = -drag_n / self.n * v / speed

    @staticmethod
    def add_to(spec: mujoco.MjSpec, scenario: Scenario) -> mujoco.MjSpec:
        """The spec with the chain of strips: a free root strip carrying C, each next strip
        hinged about y, built arched and naturally flat, with platen supports."""
        sh = scenario.sheet
        n, t = sh.n_strips, sh.thickness_m
        w = sh.width_m / n
        density = sh.grammage_g_m2 * 1e-3 / t  # kg/m^3
        k = hinge_stiffness(scenario)
        root_xy, yaw, u_nips = sheet_layout(scenario)
        body = spec.worldbody.add_body(
            name=strip_body(0), pos=[root_xy[0], root_xy[1], t / 2.0],
            quat=[math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0)],
        )  # fmt: skip
        body.add_freejoint(name=SHEET_JOINT)
        angles = arch_angles(scenario, u_nips)
        for i in range(n):
            if i > 0:
                # Turned by the arch's angle about the hinge on the parent's edge: the strip's
                # centre half a width on from the edge along its own, turned axis (with it at
                # w along the parent's axis instead, an arched hinge would sit (w / 2) sin a
                # off the parent's edge: steps of 15 um in a 5 um buckle's arch, which the flat
                # sheet kept as a zig-zag of 1.5 mrad tilts and a -0.3 um delta floor).
                a = angles[i - 1]
                body = body.add_body(
                    name=strip_body(i),
                    pos=[w / 2.0 + w / 2.0 * math.cos(a), 0.0, -w / 2.0 * math.sin(a)],
                    quat=[math.cos(a / 2.0), 0.0, math.sin(a / 2.0), 0.0],
                )  # fmt: skip
                body.add_joint(
                    name=strip_hinge(i), type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 1.0, 0.0],
                    pos=[-w / 2.0, 0.0, 0.0], stiffness=k, damping=k * sh.hinge_damping_s,
                    armature=hinge_armature(scenario),
                    # Built arched (qpos0 = the arch), unstressed flat (springref 0): paper is flat.
                    ref=a, springref=0.0,
                )  # fmt: skip
            body.add_geom(
                name=strip_geom(i), type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[w / 2.0, sh.length_m / 2.0, t / 2.0],
                density=density, friction=[1.0, 0.0, 0.0], condim=3, contype=BOX_BITS,
                conaffinity=0, rgba=[0.96, 0.96, 0.92, 1.0],
            )  # fmt: skip
            # Platen supports: one point per strip (it only needs to stop the strip turning about
            # its hinge) and, on the outer strips, one at each end too (they fix the sheet's
            # pitch): 34 contacts for 30 strips instead of a box's 120.
            ends = (-sh.length_m / 2.0 + t, sh.length_m / 2.0 - t)
            ys = (0.0, *ends) if i in (0, n - 1) else (0.0,)
            for j, y in enumerate(ys):
                body.add_geom(
                    name=strip_support(i, j), type=mujoco.mjtGeom.mjGEOM_SPHERE,
                    size=[t / 2.0, 0, 0], pos=[0.0, y, 0.0], mass=0.0, contype=SUPPORT_BITS,
                    conaffinity=0, condim=1, group=3,
                )  # fmt: skip
        return spec
