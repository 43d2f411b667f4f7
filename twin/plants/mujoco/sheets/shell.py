"""The shell sheet: a flexcomp dim=2 shell with elastic2d bending and stretching (one sheet
model: its builder, `ShellSheet.add_to`, and its reader, `ShellSheet`)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import NDArray

from twin.config import Scenario
from twin.core.model_files import BOX_BITS, SURFACE_BITS
from twin.plants.mujoco.sheets.layout import (
    arch_height_m,
    missing,
    nip_material_u,
    sheet_layout,
)

FloatArray = NDArray[np.float64]


def shell_grid(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The shell's vertices and triangles: material (u, v) (n, 2), world positions at t = 0
    (n, 3) (placed like the strips, in the same initial arch), and triangles (m, 3).

    Columns across: n_strips + 1 (vertex spacing = strip width); rows along: shell_rows.
    """
    sh = scenario.sheet
    nu, nv = sh.n_strips + 1, sh.shell_rows
    w = sh.width_m / sh.n_strips
    u = np.linspace(0.0, sh.width_m, nu)
    v = np.linspace(-sh.length_m / 2.0, sh.length_m / 2.0, nv)
    uu, vv = np.meshgrid(u, v, indexing="ij")  # (nu, nv)
    uv = np.stack([uu.ravel(), vv.ravel()], axis=1)
    root_xy, yaw, u_nips = sheet_layout(scenario)
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.stack([uv[:, 0] - w / 2.0, uv[:, 1]], axis=1)  # root strip's frame
    xy = root_xy + local @ np.array([[c, s], [-s, c]])
    u1, u2 = u_nips
    inside = (uv[:, 0] > u1) & (uv[:, 0] < u2)
    height = arch_height_m(scenario, u_nips)
    z = sh.thickness_m / 2.0 + np.where(
        inside, 0.5 * height * (1.0 - np.cos(2 * np.pi * (uv[:, 0] - u1) / (u2 - u1))), 0.0
    )
    points = np.column_stack([xy, z])
    tris = []
    for i in range(nu - 1):
        for j in range(nv - 1):
            a, b, cc, dd = i * nv + j, (i + 1) * nv + j, (i + 1) * nv + j + 1, i * nv + j + 1
            tris += [(a, b, cc), (a, cc, dd)]
    return uv, points, np.array(tris)


def _shell_xml(scenario: Scenario) -> str:
    """A flexcomp dim=2 shell: Saint Venant-Kirchhoff membrane plus Kirchhoff bending
    (elastic2d "both"), the sheet's E, nu and t. Its reference shape is its t = 0 shape (flexcomp
    has no separate rest shape), so unlike the strips its initial arch is unstressed."""
    sh, contact = scenario.sheet, scenario.contact
    _, points, tris = shell_grid(scenario)
    mass = sh.grammage_g_m2 * 1e-3 * sh.width_m * sh.length_m
    point_text = " ".join(f"{x:.9g}" for x in points.ravel())
    element_text = " ".join(str(int(i)) for i in tris.ravel())
    return (
        f'<flexcomp name="sheet" type="direct" dim="2" radius="{sh.thickness_m / 2.0:.9g}" '
        f'mass="{mass:.9g}" rgba="0.96 0.96 0.92 1" point="{point_text}" element="{element_text}">'
        f'<contact condim="3" selfcollide="none" contype="{BOX_BITS}" conaffinity="{SURFACE_BITS}" '
        f'friction="1 0 0" solref="{contact.contact_timeconst_s:.9g} 1"/>'
        f'<elasticity young="{sh.youngs_modulus_pa:.9g}" poisson="{sh.poisson_ratio:.9g}" '
        f'thickness="{sh.thickness_m:.9g}" elastic2d="both" damping="{sh.hinge_damping_s:.9g}"/>'
        '<edge equality="false"/></flexcomp>'
    )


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
            raise missing(point, float(self.data.time))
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

    def touches(self, contact: mujoco.MjContact) -> NDArray[np.bool_]:
        """(ncon,) which of the data's contacts involve the shell's flex."""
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

    @staticmethod
    def add_to(spec: mujoco.MjSpec, scenario: Scenario) -> mujoco.MjSpec:
        """A new spec with the shell: it goes in as MJCF, since flexcomp expands points and
        elements into bodies, joints and a flex at compile time, which is what its XML form
        is for."""
        xml = spec.to_xml().replace("</worldbody>", _shell_xml(scenario) + "</worldbody>", 1)
        return mujoco.MjSpec.from_string(xml)
