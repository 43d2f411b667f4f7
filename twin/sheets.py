"""The simulated sheet, seen the same way whatever its model: its pose, the material under a
point, its buckle, its contacts. `StripSheet` reads the hinged rigid strips, `ShellSheet`
the flexcomp shell (both built by `twin.mjcf`).

Material coordinates (u, v): u across the sheet from its left edge, v along travel from the
sheet's centre line (v = 0 at mid-length). The reference point C is rigid with the flat part
left of nip 1 (`twin.mjcf.reference_point_local`).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import NDArray

from twin.config import Scenario
from twin.errors import SimulationError
from twin.mjcf import nip_material_u, reference_point_local, shell_grid
from twin.names import SHEET_JOINT, resolve_id, strip_body, strip_geom

FloatArray = NDArray[np.float64]


def cross(w: FloatArray, r: FloatArray) -> FloatArray:
    """w x r for 3-vectors, written out: np.cross costs ~45 us a call on small arrays."""
    return np.array(
        [w[1] * r[2] - w[2] * r[1], w[2] * r[0] - w[0] * r[2], w[0] * r[1] - w[1] * r[0]]
    )


def _yaw(quat: FloatArray) -> float:
    w, x, y, z = quat
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _missing(point: FloatArray, time_s: float) -> SimulationError:
    return SimulationError(
        f"the sheet has left the nip at ({point[0]:.4f}, {point[1]:.4f}) m", time_s=time_s
    )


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
        self._is_sheet_geom = np.zeros(model.ngeom, dtype=bool)
        self._is_sheet_geom[geoms] = True
        joint = resolve_id(model, mujoco.mjtObj.mjOBJ_JOINT, SHEET_JOINT)
        self.root_dof = int(model.jnt_dofadr[joint])
        self._c_local = reference_point_local(scenario)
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
        c = d.xpos[root] + d.xmat[root].reshape(3, 3) @ self._c_local
        v = self.point_velocity(root, c)
        return c, _yaw(d.xquat[root]), v, float(self._vel6[2])

    def _inside(self, i: int, point: FloatArray) -> FloatArray | None:
        """The point in strip i's frame if it lies over that strip, else None."""
        body = self.bodies[i]
        local = self.data.xmat[body].reshape(3, 3).T @ (point - self.data.xpos[body])
        if abs(local[0]) <= self.width / 2.0 and abs(local[1]) <= self.half_length:
            return np.asarray(local)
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
        rot = d.xmat[self.bodies].reshape(-1, 3, 3)  # (n, 3, 3) world-from-strip
        local_all = np.einsum("nji,nj->ni", rot, point - d.xpos[self.bodies])  # R^T (p - x)
        hits = np.flatnonzero(
            (np.abs(local_all[:, 0]) <= self.width / 2.0)
            & (np.abs(local_all[:, 1]) <= self.half_length)
        )
        if hits.size == 0:
            raise _missing(point, float(d.time))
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

    def touches(self, pairs: NDArray[np.int_], _contact: mujoco.MjData) -> NDArray[np.bool_]:
        """(ncon,) which contacts involve the sheet (pairs: d.contact.geom)."""
        return np.asarray(self._is_sheet_geom[pairs].any(axis=1))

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
            speed = math.hypot(v[0], v[1])
            d.xfrc_applied[body, :] = 0.0
            if speed > 1e-9:
                d.xfrc_applied[body, 0:2] = -drag_n / self.n * v / speed


class ShellSheet:
    """The flexcomp shell: vertices on a grid of material coordinates, triangles between."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, scenario: Scenario) -> None:
        self.model, self.data, self.scenario = model, data, scenario
        self.uv, _, self.triangles = shell_grid(scenario)  # (n, 2), _, (m, 3)
        self.flex = 0
        start = int(model.flex_vertadr[self.flex])
        count = int(model.flex_vertnum[self.flex])
        self._verts = slice(start, start + count)
        bodies = model.flex_vertbodyid[self._verts]
        self.bodies = bodies
        self.dofs = model.body_dofadr[bodies]  # (n,) each vertex: slide joints x, y, z
        # The flat part left of nip 1 at t = 0 (20 mm clear of it) carries the sheet's pose.
        self._left = np.flatnonzero(self.uv[:, 0] < nip_material_u(scenario)[0] - 0.02)
        self._uv_left_mean = self.uv[self._left].mean(axis=0)
        self._c_uv = self._reference_uv()

    def _reference_uv(self) -> FloatArray:
        sh = self.scenario.sheet
        return np.array([sh.width_m / 2.0, sh.length_m / 2.0 - sh.reference_from_leading_edge_m])

    def _xyz(self) -> FloatArray:
        return self.data.flexvert_xpos[self._verts]

    def _vel(self) -> FloatArray:
        qvel = self.data.qvel
        return np.stack([qvel[self.dofs], qvel[self.dofs + 1], qvel[self.dofs + 2]], axis=1)

    def set_velocity(self, vx: float, vy: float) -> None:
        self.data.qvel[self.dofs] = vx
        self.data.qvel[self.dofs + 1] = vy

    def pose(self) -> tuple[FloatArray, float, FloatArray, float]:
        """(C in world, phi, C's velocity, phidot): a rigid fit (2-D Kabsch) of the flat part
        left of nip 1 to its material coordinates."""
        xyz, vel = self._xyz()[self._left], self._vel()[self._left]
        centre = xyz.mean(axis=0)
        du = self.uv[self._left] - self._uv_left_mean
        dx = xyz[:, :2] - centre[:2]
        h = du.T @ dx
        phi = math.atan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1])
        c, s = math.cos(phi), math.sin(phi)
        rot = np.array([[c, -s], [s, c]])
        c_xy = centre[:2] + rot @ (self._c_uv - self._uv_left_mean)
        v_mean = vel.mean(axis=0)
        dv = vel[:, :2] - v_mean[:2]
        omega = float(np.sum(dx[:, 0] * dv[:, 1] - dx[:, 1] * dv[:, 0]) / np.sum(dx**2))
        r = c_xy - centre[:2]
        v_c = np.array([v_mean[0] - omega * r[1], v_mean[1] + omega * r[0], v_mean[2]])
        return np.array([c_xy[0], c_xy[1], centre[2]]), phi, v_c, omega

    def _barycentric(self, point: FloatArray) -> tuple[int, FloatArray]:
        xy = self._xyz()[:, :2]
        a, b, c = xy[self.triangles[:, 0]], xy[self.triangles[:, 1]], xy[self.triangles[:, 2]]
        v0, v1, v2 = b - a, c - a, point[:2] - a
        den = v0[:, 0] * v1[:, 1] - v1[:, 0] * v0[:, 1]
        l1 = (v2[:, 0] * v1[:, 1] - v1[:, 0] * v2[:, 1]) / den
        l2 = (v0[:, 0] * v2[:, 1] - v2[:, 0] * v0[:, 1]) / den
        inside = np.flatnonzero((l1 >= 0) & (l2 >= 0) & (l1 + l2 <= 1))
        if inside.size == 0:
            raise _missing(point, float(self.data.time))
        k = int(inside[0])
        return k, np.array([1.0 - l1[k] - l2[k], l1[k], l2[k]])

    def material_at(self, point: FloatArray) -> tuple[FloatArray, FloatArray]:
        k, lam = self._barycentric(point)
        tri = self.triangles[k]
        return lam @ self.uv[tri], lam @ self._vel()[tri]

    def top_at(self, point: FloatArray) -> float:
        k, lam = self._barycentric(point)
        return float(
            lam @ self._xyz()[self.triangles[k], 2] + self.scenario.sheet.thickness_m / 2.0
        )

    def touches(self, _pairs: NDArray[np.int_], contact: mujoco.MjData) -> NDArray[np.bool_]:
        return np.asarray((contact.flex == self.flex).any(axis=1))

    def section(self) -> FloatArray:
        """(columns, 3) the sheet's cross-section along the nip line (world y = 0): each
        column of vertices interpolated between the two rows that bracket it."""
        sh = self.scenario.sheet
        xyz = self._xyz().reshape(sh.n_strips + 1, sh.shell_rows, 3)
        out = np.empty((xyz.shape[0], 3))
        for i, column in enumerate(xyz):
            y = column[:, 1]
            j = int(np.clip(np.searchsorted(y, 0.0), 1, len(y) - 1))
            f = (0.0 - y[j - 1]) / (y[j] - y[j - 1]) if y[j] != y[j - 1] else 0.0
            out[i] = column[j - 1] + f * (column[j] - column[j - 1])
        return out

    def buckle_height(self) -> float:
        xyz, b = self._xyz(), self.scenario.mechanism.nip_half_span_m
        inside = np.abs(xyz[:, 0]) < b
        top = xyz[inside, 2] - self.scenario.sheet.thickness_m / 2.0
        return float(top.max()) if inside.any() else 0.0

    def apply_load(self, force_n: FloatArray) -> None:
        """A steady in-plane force (2,) on the sheet's row of vertices nearest the nip line
        (so that it turns nothing: a vertex carries no torque), shared evenly."""
        y = self._xyz()[:, 1]
        row = np.abs(y - y[np.argmin(np.abs(y))]) < 1e-9 + 0.5 * np.diff(np.sort(y)).max()
        self.data.xfrc_applied[self.bodies, :] = 0.0
        self.data.xfrc_applied[self.bodies[row], 0:2] = force_n / int(row.sum())

    def apply_drag(self, drag_n: float) -> None:
        vel = self._vel()
        speed = np.hypot(vel[:, 0], vel[:, 1])
        moving = speed > 1e-9
        per_vertex = drag_n / len(self.bodies)
        force = np.zeros((len(self.bodies), 2))
        force[moving] = -per_vertex * vel[moving, :2] / speed[moving, None]
        self.data.xfrc_applied[self.bodies, 0:2] = force
