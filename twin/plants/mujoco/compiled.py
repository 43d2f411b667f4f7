"""The MuJoCo plant's compiled backend: the per-period work of
`twin.plants.mujoco.plant.MujocoPlant` (servo targets, the nip rows and their creep law, the
nip forces, the contact velocities, the health check, the measurement of the sheet, the
side-by-side kinematics and the row of every sample) compiled by numba over the MjData arrays.
A control period is one call (`period`): MuJoCo's own `mj_step2` and `mj_step1`, called by
address from compiled code (`twin.plants.mujoco.raw`), and the kernels between them, with no
Python between physics steps (the loop 1.31x a raw `mujoco.rollout` of the model against
1.62x with Python ordering the same calls, `step_from_python`; bit-for-bit the same run).
The plant chooses it (`MujocoPlant.backend`) and the one loop (`twin.engine.loop.run_loop`)
drives it as it drives the reference backend
(`twin.plants.backend.ReferenceBackend` on the plant's own Python), to which it is tested equal
on every recorded field (`tests/test_fast_twin.py`, to the bit). The plant's Python is the
specification; each kernel here says which method it follows, in the same order of arithmetic.

Scope: the strip sheet (the shell sheet's flex measurement runs on the reference backend).
"""

from __future__ import annotations

import copy
import enum
import math
from typing import TYPE_CHECKING, Any

import mujoco
import numba
import numpy as np
from numpy.typing import NDArray

from twin.core.errors import ModelError, SimulationError
from twin.core.kernel import jit_kernels, use_source_keyed_cache
from twin.core.model import DELTA, PHI, PHI1, TH1, X, Y, constraint_residual, sheet_rates
from twin.plants.mujoco import nip_law, raw
from twin.plants.mujoco.nips import LOST_CONTACT_FRACTION, MAX_ROWS, SLIDING_FRACTION
from twin.plants.mujoco.servo import advance_targets
from twin.plants.mujoco.sheets import StripSheet
from twin.plants.mujoco.sheets.layout import missing
from twin.records.table import SampleTable, columns_of
from twin.records.trajectory import TWIN_SAMPLE_FLAGS, TWIN_SAMPLE_LAYOUT

if TYPE_CHECKING:  # the plant chooses this backend; it is not imported here
    from twin.plants.mujoco.plant import MujocoPlant

use_source_keyed_cache()  # before the first @numba.njit(cache=True) below
jit_kernels()  # the kernels these compiled functions call (`nip_law`'s), told to numba

FloatArray = NDArray[np.float64]


class Status(enum.IntEnum):
    """What a kernel reports (a compiled kernel cannot raise); `CompiledTwin._raise` turns each
    into the error the reference plant raises."""

    OK = 0
    BAD_CONDIM = 1  # a wheel-sheet contact with condim != 3
    TOO_MANY_ROWS = 2  # more wheel-sheet contacts than `twin.plants.mujoco.nips.MAX_ROWS`
    NO_SHEET_AT_NIP1 = 3  # no strip under the nip's point
    NO_SHEET_AT_NIP2 = 4
    WARNING = 5  # MuJoCo reported a warning (an unstable step)
    NON_FINITE_STATE = 6


# What the kernels return: the statuses as plain integers (a kernel that returns an IntEnum
# member has numba box it through Python's enum machinery, 26,000 times a paper run and 8 % of
# its loop); `Status(code)` names one.
OK, BAD_CONDIM, TOO_MANY_ROWS, NO_SHEET_AT_NIP1, NO_SHEET_AT_NIP2, WARNING, NON_FINITE_STATE = (
    int(status) for status in Status
)


# idx rows (two columns, nip 1 and nip 2): the model's ids the kernels index with.
(I_WHEEL_GEOM, I_STEER_QPOS, I_ROLL_QPOS, I_ROLL_DOF, I_STEER_DOF, I_WHEEL_BODY, I_DRIVE,
 I_STEER, I_STEER_RATE, I_DRIVE_TORQUE, I_STEER_TORQUE) = range(11)  # fmt: skip
# prm: the run's constants.
(P_H, P_R, P_MU, P_NIP_FORCE, P_K_ALONG, P_K_ACROSS, P_B, P_DRAG, P_PHYSICAL, P_WIDTH,
 P_HALF_LENGTH, P_THICKNESS, P_SIGMA, P_PERIOD, P_C_LOCAL) = range(15)  # fmt: skip
N_PRM = P_C_LOCAL + 3
# ist: the integer state: the strip last found under each nip (`StripSheet._locate`'s hint).
S_HINT = 0
#: The columns of a table row (`twin.records.table`): the plant's sample fields
#: (`TWIN_SAMPLE_LAYOUT`), then p, pdot and time; (start, stop) of each.
TWIN_COLUMNS = columns_of(TWIN_SAMPLE_LAYOUT)
N_COLUMNS = max(stop for _, stop in TWIN_COLUMNS.values())
# Each column's start, as the kernels index a row (compile-time constants for numba).
C_NORMAL = TWIN_COLUMNS["normal_force_n"][0]
C_SLIP_ALONG = TWIN_COLUMNS["slip_along_m_s"][0]
C_SLIP_ACROSS = TWIN_COLUMNS["slip_across_m_s"][0]
C_SLIP_RATIO = TWIN_COLUMNS["slip_ratio"][0]
C_SLIDING = TWIN_COLUMNS["sliding"][0]
C_FRICTION = TWIN_COLUMNS["friction_force_n"][0]
C_TRACTION_ALONG = TWIN_COLUMNS["traction_along_n"][0]
C_TRACTION_ACROSS = TWIN_COLUMNS["traction_across_n"][0]
C_LOST = TWIN_COLUMNS["lost_contact"][0]
C_HEIGHT = TWIN_COLUMNS["buckle_height_m"][0]
C_RESIDUAL = TWIN_COLUMNS["constraint_residual"][0]
C_ANALYTIC = TWIN_COLUMNS["analytic_p"][0]
C_RECONSTRUCTION = TWIN_COLUMNS["reconstruction_p"][0]
C_P = TWIN_COLUMNS["p"][0]
C_PDOT = TWIN_COLUMNS["pdot"][0]
C_TIME = TWIN_COLUMNS["time_s"][0]

_jit = numba.njit(cache=True, nogil=True)


# ------------------------------------------------------------------------ small helpers
@_jit
def _body_velocity(cvel, xpos, subtree_com, rootid, body, out):
    """`mj_objectVelocity(mjOBJ_BODY, body, flg_local=0)`: (angular, linear at xpos)."""
    root = rootid[body]
    dx = xpos[body, 0] - subtree_com[root, 0]
    dy = xpos[body, 1] - subtree_com[root, 1]
    dz = xpos[body, 2] - subtree_com[root, 2]
    wx, wy, wz = cvel[body, 0], cvel[body, 1], cvel[body, 2]
    out[0], out[1], out[2] = wx, wy, wz
    out[3] = cvel[body, 3] - (dy * wz - dz * wy)
    out[4] = cvel[body, 4] - (dz * wx - dx * wz)
    out[5] = cvel[body, 5] - (dx * wy - dy * wx)


@_jit
def _point_velocity(cvel, xpos, subtree_com, rootid, body, px, py, pz, vel6, out):
    """`StripSheet.point_velocity`: the body's velocity at a world point, (3,) into out."""
    _body_velocity(cvel, xpos, subtree_com, rootid, body, vel6)
    rx, ry, rz = px - xpos[body, 0], py - xpos[body, 1], pz - xpos[body, 2]
    out[0] = vel6[3] + (vel6[1] * rz - vel6[2] * ry)
    out[1] = vel6[4] + (vel6[2] * rx - vel6[0] * rz)
    out[2] = vel6[5] + (vel6[0] * ry - vel6[1] * rx)


@_jit
def _inside(xpos, xmat, body, px, py, pz, width, half_length, local):
    """`StripSheet._inside`: the point in the strip's frame, and whether it lies over it."""
    rx, ry, rz = px - xpos[body, 0], py - xpos[body, 1], pz - xpos[body, 2]
    m = xmat[body]
    local[0] = m[0] * rx + m[3] * ry + m[6] * rz
    local[1] = m[1] * rx + m[4] * ry + m[7] * rz
    local[2] = m[2] * rx + m[5] * ry + m[8] * rz
    return abs(local[0]) <= width / 2.0 and abs(local[1]) <= half_length


@_jit
def _locate(xpos, xmat, bodies, prm, ist, k, px, py, pz, local):
    """`StripSheet._locate`: the strip under the point (nip k's hint first), -1 if none."""
    width, half = prm[P_WIDTH], prm[P_HALF_LENGTH]
    n = bodies.shape[0]
    hint = ist[S_HINT + k]
    if hint >= 0:
        for i in (hint, hint - 1, hint + 1):
            if 0 <= i < n and _inside(xpos, xmat, bodies[i], px, py, pz, width, half, local):
                ist[S_HINT + k] = i
                return i
    for i in range(n):
        if _inside(xpos, xmat, bodies[i], px, py, pz, width, half, local):
            ist[S_HINT + k] = i
            return i
    return -1


# ---------------------------------------------------------------------- per physics step
@_jit
def before_step(u, tg, ff, ctrl, idx, prm, bodies, cvel, xpos, subtree_com, rootid, xfrc,
                vel6):  # fmt: skip
    """`MujocoPlant.step` before each `mj_step2`: the servo targets advanced by one step of
    u held, written with the feedforward torques, and the platen drag (`StripSheet.
    apply_drag`)."""
    advance_targets(tg, u, prm[P_H])
    for k in range(2):
        ctrl[idx[I_DRIVE, k]] = tg[k]
        ctrl[idx[I_STEER, k]] = tg[2 + k]
        ctrl[idx[I_STEER_RATE, k]] = tg[4 + k]
        ctrl[idx[I_DRIVE_TORQUE, k]] = ff[k]
        ctrl[idx[I_STEER_TORQUE, k]] = ff[2 + k]
    drag = prm[P_DRAG]
    if drag > 0.0:
        n = bodies.shape[0]
        for body in bodies:
            _body_velocity(cvel, xpos, subtree_com, rootid, body, vel6)
            speed = math.sqrt(vel6[3] * vel6[3] + vel6[4] * vel6[4])
            for j in range(6):
                xfrc[body, j] = 0.0
            if speed > 1e-9:
                xfrc[body, 0] = -drag / n * vel6[3] / speed
                xfrc[body, 1] = -drag / n * vel6[4] / speed


@_jit
def step_solved(warnings, efc_force, count, rows_k, rows_a, rows_rot, qvel, roll_dof, law,
                state, forces):  # fmt: skip
    """`MujocoPlant.step` after each `mj_step2`, once MuJoCo reported no warning (an unstable
    step resets its data and its rows): the nips' forces and law state (`nip_law.after_solve`)."""
    for w in warnings:
        if w:
            return WARNING
    nip_law.after_solve(efc_force, count, rows_k, rows_a, rows_rot, qvel, roll_dof, law, state,
                        forces)  # fmt: skip
    return OK


@_jit
def step_rows(geom, dim, efc_address, frame, dist, cpos, friction, mu, is_sheet, wheel_geom,
              steer_qpos, roll_dof, qpos, qvel, efc_j, nv, efc_vel, efc_aref, efc_r, efc_d, law,
              state, count, rows_c, rows_k, rows_a, rows_rot, rows_depth, rows_pos):  # fmt: skip
    """`NipRows.update` after each `mj_step1`: the wheel-sheet rows found and rotated onto the
    headings (`nip_law.find_rows`), then set to the law's step (`nip_law.apply_law`)."""
    on_sheet = np.zeros(geom.shape[0], dtype=np.bool_)
    for c in range(geom.shape[0]):
        on_sheet[c] = is_sheet[geom[c, 0]] or is_sheet[geom[c, 1]]
    status = nip_law.find_rows(geom, on_sheet, dim, efc_address, frame, dist, cpos, wheel_geom,
                               steer_qpos, qpos, True, efc_j, nv, efc_vel, efc_aref, rows_c,
                               rows_k, rows_a, rows_rot, rows_depth, rows_pos, count)  # fmt: skip
    if status != nip_law.OK:
        return BAD_CONDIM if status == nip_law.BAD_CONDIM else TOO_MANY_ROWS
    if law[nip_law.L_PHYSICAL] > 0.0:
        nip_law.apply_law(count, rows_c, rows_k, rows_a, rows_rot, rows_depth, qvel, roll_dof,
                          law, state, efc_vel, efc_aref, efc_r, efc_d, friction, mu)  # fmt: skip
    return OK


@_jit
def after_step(idx, prm, qpos, qvel, xpos, xmat, cvel, subtree_com, rootid, bodies, efc_vel,
               ist, count, rows_k, rows_a, rows_rot, rows_depth, rows_pos, acc):  # fmt: skip
    """`MujocoPlant.step` after each `nips.update`: the rolling rates, each nip's contact
    point and the sheet's velocity there as the wheel side sees it (`MujocoPlant.
    _contact_velocities`) added to the period's sums acc = (roll 2, velocity 2 x 2, point
    2 x 2). Returns NO_SHEET_AT_NIP1 or 2 when a lifted wheel has no sheet under it."""
    r = prm[P_R]
    along, across, depth = np.zeros(2), np.zeros(2), np.zeros(2)
    nip_law.nip_slip(count, rows_k, rows_a, rows_rot, rows_depth, efc_vel, along, across, depth)
    points, weight = np.zeros((2, 3)), np.zeros(2)
    counts = np.zeros(2, dtype=np.int64)
    for c in range(count[0]):
        k, w = rows_k[c], rows_depth[c]
        for j in range(3):
            points[k, j] += w * rows_pos[c, j]
        weight[k] += w
        counts[k] += 1
    vel6, local, v = np.empty(6), np.empty(3), np.empty(3)
    for k in range(2):
        body = idx[I_WHEEL_BODY, k]
        acc[k] += qvel[idx[I_ROLL_DOF, k]]
        lx, ly, lz = xpos[body, 0], xpos[body, 1], xpos[body, 2] - r
        if weight[k] > 0.0:
            for j in range(3):
                points[k, j] /= weight[k]
        else:
            points[k, 0], points[k, 1], points[k, 2] = lx, ly, lz
        if counts[k] == 0:
            i = _locate(xpos, xmat, bodies, prm, ist, k, lx, ly, lz, local)
            if i < 0:
                return NO_SHEET_AT_NIP1 if k == 0 else NO_SHEET_AT_NIP2
            _point_velocity(cvel, xpos, subtree_com, rootid, bodies[i], lx, ly, lz, vel6, v)
            vx, vy = v[0], v[1]
        else:
            _body_velocity(cvel, xpos, subtree_com, rootid, body, vel6)
            l0 = points[k, 0] - xpos[body, 0]
            l1 = points[k, 1] - xpos[body, 1]
            l2 = points[k, 2] - xpos[body, 2]
            wx = vel6[3] + (vel6[1] * l2 - vel6[2] * l1)
            wy = vel6[4] + (vel6[2] * l0 - vel6[0] * l2)
            psi = qpos[idx[I_STEER_QPOS, k]]
            sn, cs = math.sin(psi), math.cos(psi)
            vx = wx + along[k] * sn + across[k] * cs
            vy = wy + along[k] * cs + across[k] * -sn
        acc[2 + 2 * k] += vx
        acc[3 + 2 * k] += vy
        acc[6 + 2 * k] += points[k, 0]
        acc[7 + 2 * k] += points[k, 1]
    return OK


@_jit
def _word(address, offset):
    """The int64 at `address + offset` (a pointer field of MjData, `raw.DataLayout`)."""
    return numba.carray(raw.i64_at(address + offset), 1)[0]


@_jit
def _int(address, offset):
    return numba.carray(raw.i32_at(address + offset), 1)[0]


@_jit
def _rows(d_addr, off, name, n):
    """MjData's row array `name` (an offset of `raw`), n values, where it lies this step."""
    return numba.carray(raw.f64_at(_word(d_addr, off[name])), n)


@_jit
def period(functions, m_addr, d_addr, off, n_sub, nv, u, tg, ff, ctrl, idx, prm, bodies, cvel,
           xpos, xmat, subtree_com, rootid, xfrc, vel6, warnings, qpos, qvel, is_sheet,
           wheel_geom, steer_qpos, roll_dof, law, state, forces, ist, count, rows_c, rows_k,
           rows_a, rows_rot, rows_depth, rows_pos, acc):  # fmt: skip
    """One control period with u held, in one call: per physics step `before_step`, MuJoCo's
    own `mj_step2` (`functions[1]`, on the raw model and data), `step_solved`, `mj_step1`
    (`functions[0]`), `step_rows` and `after_step`, in the order `step_from_python` calls them,
    on the same arrays: the rows read where this step's data holds them (`raw.DataLayout`
    offsets `off`), each contact's fields copied out and the cone the law sets on it
    (`friction`, `mu`) copied back. Returns the first status that is not OK."""
    size = off[raw.C_SIZE]
    for _ in range(n_sub):
        before_step(u, tg, ff, ctrl, idx, prm, bodies, cvel, xpos, subtree_com, rootid, xfrc,
                    vel6)  # fmt: skip
        raw.call_step(functions[1], m_addr, d_addr)
        nefc = _int(d_addr, off[raw.O_NEFC])
        status = step_solved(warnings, _rows(d_addr, off, raw.O_EFC_FORCE, nefc), count, rows_k,
                             rows_a, rows_rot, qvel, roll_dof, law, state, forces)  # fmt: skip
        if status != OK:
            return status
        raw.call_step(functions[0], m_addr, d_addr)
        ncon = _int(d_addr, off[raw.O_NCON])
        nefc = _int(d_addr, off[raw.O_NEFC])
        first = _word(d_addr, off[raw.O_CONTACT])
        geom = np.empty((ncon, 2), dtype=np.int32)
        dim, efc_address = np.empty(ncon, dtype=np.int32), np.empty(ncon, dtype=np.int32)
        frame, dist, cpos = np.empty((ncon, 9)), np.empty(ncon), np.empty((ncon, 3))
        friction, mu = np.empty((ncon, 5)), np.empty(ncon)
        for c in range(ncon):
            f = numba.carray(raw.f64_at(first + c * size), size // 8)
            i = numba.carray(raw.i32_at(first + c * size), size // 4)
            dist[c], mu[c] = f[off[raw.C_DIST] // 8], f[off[raw.C_MU] // 8]
            for j in range(3):
                cpos[c, j] = f[off[raw.C_POS] // 8 + j]
            for j in range(9):
                frame[c, j] = f[off[raw.C_FRAME] // 8 + j]
            for j in range(5):
                friction[c, j] = f[off[raw.C_FRICTION] // 8 + j]
            dim[c], efc_address[c] = i[off[raw.C_DIM] // 4], i[off[raw.C_EFC_ADDRESS] // 4]
            geom[c, 0], geom[c, 1] = i[off[raw.C_GEOM] // 4], i[off[raw.C_GEOM] // 4 + 1]
        efc_vel = _rows(d_addr, off, raw.O_EFC_VEL, nefc)
        status = step_rows(
            geom, dim, efc_address, frame, dist, cpos, friction, mu, is_sheet, wheel_geom,
            steer_qpos, roll_dof, qpos, qvel, _rows(d_addr, off, raw.O_EFC_J, nefc * nv), nv,
            efc_vel, _rows(d_addr, off, raw.O_EFC_AREF, nefc),
            _rows(d_addr, off, raw.O_EFC_R, nefc), _rows(d_addr, off, raw.O_EFC_D, nefc), law,
            state, count, rows_c, rows_k, rows_a, rows_rot, rows_depth, rows_pos,
        )  # fmt: skip
        if status != OK:
            return status
        for c in range(ncon):  # the law's cone on each contact, written back to MuJoCo's
            f = numba.carray(raw.f64_at(first + c * size), size // 8)
            for j in range(5):
                f[off[raw.C_FRICTION] // 8 + j] = friction[c, j]
            f[off[raw.C_MU] // 8] = mu[c]
        status = after_step(idx, prm, qpos, qvel, xpos, xmat, cvel, subtree_com, rootid, bodies,
                            efc_vel, ist, count, rows_k, rows_a, rows_rot, rows_depth, rows_pos,
                            acc)  # fmt: skip
        if status != OK:
            return status
    return OK


# ------------------------------------------------------------------------ per period
@_jit
def _sheet_rates_at(sg, q, x1, y1, x2, v, out):
    rates = sheet_rates(sg, q[0], q[1], q[3], x1, y1, x2, v[0], v[1], v[2], v[3])
    for j in range(4):
        out[j] = rates[j]


@_jit
def _rolling_velocities(b, speed, steer_start, steer_end, f, v):
    for k in range(2):
        a = (1.0 - f) * steer_start[k] + f * steer_end[k]
        v[2 * k], v[2 * k + 1] = speed[k] * math.sin(a), speed[k] * math.cos(a)


@_jit
def _kinematics_step(prm, q, steer_start, steer_end, mean, with_slip, out):
    """`twin.plants.mujoco.side_by_side.kinematics_step`: one RK4 step of (x, y, phi, delta)."""
    b, r, sg, dt = prm[P_B], prm[P_R], prm[P_SIGMA], prm[P_PERIOD]
    ks = np.empty((4, 4))
    stage = np.empty(4)
    v = np.empty(4)
    speed = np.empty(2)
    speed[0], speed[1] = r * mean[0], r * mean[1]
    x1, y1, x2 = -b, 0.0, b
    if with_slip:
        x1, y1, x2 = mean[6], mean[7], mean[8]
        for j in range(4):
            v[j] = mean[2 + j]
    for s_i in range(4):
        if s_i == 0:
            frac, scale = 0.0, 0.0
        elif s_i == 3:
            frac, scale = 1.0, dt
        else:
            frac, scale = 0.5, 0.5 * dt
        for j in range(4):
            stage[j] = q[j] + scale * ks[s_i - 1, j] if s_i > 0 else q[j]
        if not with_slip:
            _rolling_velocities(b, speed, steer_start, steer_end, (frac * dt) / dt, v)
        _sheet_rates_at(sg, stage, x1, y1, x2, v, ks[s_i])
    for j in range(4):
        out[j] = q[j] + (dt / 6.0) * (ks[0, j] + 2.0 * (ks[1, j] + ks[2, j]) + ks[3, j])


@_jit
def measure_row(i, time_s, advance, idx, prm, qpos, qvel, xpos, xmat, xquat, cvel,
                subtree_com, rootid, bodies, efc_vel, warnings, ist, count, rows_k, rows_a,
                rows_rot, rows_depth, forces, state, acc, n_sub, side, table,
                section):  # fmt: skip
    """The period's end: `MujocoPlant.check_health`, `measure`, `side.advance` (when
    `advance`) and `sample` into table row i (`TWIN_COLUMNS`), and the sheet's section
    (`StripSheet.section`) when `section` has rows. acc (the period's sums) is reset."""
    for w in warnings:
        if w:
            return WARNING
    for j in range(qpos.shape[0]):
        if not math.isfinite(qpos[j]):
            return NON_FINITE_STATE
    for j in range(qvel.shape[0]):
        if not math.isfinite(qvel[j]):
            return NON_FINITE_STATE
    r, mu = prm[P_R], prm[P_MU]
    row = table[i]
    vel6, local, v = np.empty(6), np.empty(3), np.empty(3)
    # The sheet's pose (`StripSheet.pose`), from the root strip.
    root = bodies[0]
    m = xmat[root]
    cl = prm[P_C_LOCAL : P_C_LOCAL + 3]
    cx = xpos[root, 0] + (m[0] * cl[0] + m[1] * cl[1] + m[2] * cl[2])
    cy = xpos[root, 1] + (m[3] * cl[0] + m[4] * cl[1] + m[5] * cl[2])
    cz = xpos[root, 2] + (m[6] * cl[0] + m[7] * cl[1] + m[8] * cl[2])
    _point_velocity(cvel, xpos, subtree_com, rootid, root, cx, cy, cz, vel6, v)
    vcx, vcy, omega_z = v[0], v[1], vel6[2]
    qw, qx, qy, qz = xquat[root, 0], xquat[root, 1], xquat[root, 2], xquat[root, 3]
    phi = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    # The nips.
    along, across, depth = np.zeros(2), np.zeros(2), np.zeros(2)
    nip_law.nip_slip(count, rows_k, rows_a, rows_rot, rows_depth, efc_vel, along, across, depth)
    points = np.empty((2, 3))
    material = np.empty((2, 2))
    v_mat = np.empty((2, 3))
    for k in range(2):
        body = idx[I_WHEEL_BODY, k]
        points[k, 0], points[k, 1], points[k, 2] = xpos[body, 0], xpos[body, 1], xpos[body, 2] - r
        s = _locate(xpos, xmat, bodies, prm, ist, k, points[k, 0], points[k, 1], points[k, 2],
                    local)  # fmt: skip
        if s < 0:
            return NO_SHEET_AT_NIP1 if k == 0 else NO_SHEET_AT_NIP2  # the caller names the point
        material[k, 0] = (s + 0.5) * prm[P_WIDTH] + local[0]
        material[k, 1] = local[1]
        _point_velocity(cvel, xpos, subtree_com, rootid, bodies[s], points[k, 0], points[k, 1],
                        points[k, 2], vel6, v)  # fmt: skip
        v_mat[k, 0], v_mat[k, 1], v_mat[k, 2] = v[0], v[1], v[2]
        normal = forces[k]
        friction = math.sqrt(forces[2 + k] * forces[2 + k] + forces[4 + k] * forces[4 + k])
        row[C_NORMAL + k] = normal
        row[C_SLIP_ALONG + k] = along[k]
        row[C_SLIP_ACROSS + k] = across[k]
        row[C_SLIP_RATIO + k] = math.sqrt(along[k] * along[k] + across[k] * across[k]) / max(
            r * abs(qvel[idx[I_ROLL_DOF, k]]), 1e-12
        )
        if prm[P_PHYSICAL] > 0.0:
            row[C_SLIDING + k] = state[k, nip_law.SLIDING]
        else:
            row[C_SLIDING + k] = (
                1.0 if (normal > 0.0 and friction >= SLIDING_FRACTION * mu * normal) else 0.0
            )
        row[C_FRICTION + k] = friction
        row[C_TRACTION_ALONG + k] = forces[2 + k]
        row[C_TRACTION_ACROSS + k] = forces[4 + k]
        row[C_LOST + k] = 1.0 if normal < LOST_CONTACT_FRACTION * prm[P_NIP_FORCE] else 0.0
    ch0, ch1 = points[1, 0] - points[0, 0], points[1, 1] - points[0, 1]
    ch2 = points[1, 2] - points[0, 2]
    distance = math.sqrt(ch0 * ch0 + ch1 * ch1 + ch2 * ch2)
    du, dv = material[1, 0] - material[0, 0], material[1, 1] - material[0, 1]
    delta = math.sqrt(du * du + dv * dv) - distance
    delta_dot = ((v_mat[0, 0] - v_mat[1, 0]) * ch0 + (v_mat[0, 1] - v_mat[1, 1]) * ch1
                 + (v_mat[0, 2] - v_mat[1, 2]) * ch2) / distance  # fmt: skip
    p, pdot = row[C_P : C_P + 8], row[C_PDOT : C_PDOT + 8]
    p[X], p[Y], p[PHI], p[DELTA] = cx, cy, phi, delta
    pdot[X], pdot[Y], pdot[PHI], pdot[DELTA] = vcx, vcy, omega_z, delta_dot
    for k in range(2):
        p[TH1 + k] = qpos[idx[I_ROLL_QPOS, k]]
        pdot[TH1 + k] = qvel[idx[I_ROLL_DOF, k]]
        p[PHI1 + k] = qpos[idx[I_STEER_QPOS, k]]
        pdot[PHI1 + k] = qvel[idx[I_STEER_DOF, k]]
    row[C_TIME] = time_s
    # The buckle height (`StripSheet.buckle_height`).
    top, found = 0.0, False
    for body in bodies:
        if abs(xpos[body, 0]) < prm[P_B]:
            z = xpos[body, 2] - prm[P_THICKNESS] / 2.0
            if not found or z > top:
                top, found = z, True
    row[C_HEIGHT] = top if found else 0.0
    # The side-by-side (`SideBySide.advance` with the period's means), then its columns.
    if advance:
        mean = np.empty(10)
        for j in range(10):
            mean[j] = acc[j] / n_sub
        steer_start, steer_end = side[8:10].copy(), p[6:8].copy()
        out = np.empty(4)
        _kinematics_step(prm, side[0:4], steer_start, steer_end, mean, False, out)
        side[0:4] = out
        _kinematics_step(prm, side[4:8], steer_start, steer_end, mean, True, out)
        side[4:8] = out
        side[8:10] = steer_end
    acc[:] = 0.0
    row[C_ANALYTIC : C_ANALYTIC + 4] = side[0:4]
    row[C_RECONSTRUCTION : C_RECONSTRUCTION + 4] = side[4:8]
    res = constraint_residual(prm[P_B], prm[P_R], prm[P_SIGMA], p, pdot)
    for j in range(4):
        row[C_RESIDUAL + j] = res[j]
    if section.shape[0] > 0:
        _section(xpos, xmat, bodies, prm[P_WIDTH], section[i])
    return OK


@_jit
def _section(xpos, xmat, bodies, width, out):
    """`StripSheet.section`: (n + 1, 3), each strip's edges where it crosses world y = 0."""
    n = bodies.shape[0]
    for i in range(n):
        body = bodies[i]
        m = xmat[body]
        s = -xpos[body, 1] / m[4]
        for j in range(3):
            centre = xpos[body, j] + m[3 * j + 1] * s
            half = m[3 * j] * (width / 2.0)
            if i == 0:
                out[0, j] = centre - half
            out[i + 1, j] = centre + half


#: The share of MuJoCo's arena (arena and stack together, the most each has held) past which a
#: period is stepped from Python. The paper scenario's uses 1 % of its 16 MB (0.17 MB; 0.5 MB at
#: twice the strips): MuJoCo's fatal errors in a step are this memory running out.
ARENA_SHARE = 0.5


# ----------------------------------------------------------------------------- the run
class CompiledTwin:
    """The plant's compiled backend (a `twin.engine.loop.Backend`): a `MujocoPlant`, set up by
    its own reset, measured and stepped by the kernels."""

    #: The loop hands its built-in laws' commands straight over (`hold`), no Python call.
    compiles = True
    layout = TWIN_SAMPLE_LAYOUT
    flags = TWIN_SAMPLE_FLAGS

    def __init__(self, plant: MujocoPlant, scratch: bool = False) -> None:
        """`scratch`: on a copy of the plant's data and state (`warm_up`)."""
        if not isinstance(plant.sheet, StripSheet) or not plant.nips.rotate:
            raise ModelError("the compiled backend runs the strip sheet (use fast=False)")
        self.plant = plant
        self.n_strips = plant.scenario.sheet.n_strips
        self.period_s = plant.scenario.simulation.control_period_s
        m, ids, sc = plant.model, plant.ids, plant.scenario
        d = copy.copy(plant.data) if scratch else plant.data
        self.m, self.d = m, d
        nips = ids.nips
        self.idx = np.array(
            [[n.wheel_geom for n in nips], [n.steer_qpos for n in nips],
             [n.roll_qpos for n in nips], [n.roll_dof for n in nips],
             [n.steer_dof for n in nips], [n.wheel_body for n in nips],
             [n.drive for n in nips], [n.steer for n in nips], [n.steer_rate for n in nips],
             [n.drive_torque for n in nips], [n.steer_torque for n in nips]], dtype=np.int64,
        )  # fmt: skip
        sheet = plant.sheet
        side_model = plant.side.model
        self.prm = np.zeros(N_PRM)
        self.prm[:P_C_LOCAL] = (
            m.opt.timestep, sc.mechanism.wheel_radius_m, sc.contact.wheel_friction,
            sc.contact.nip_force_n, plant.nips.k_along, plant.nips.k_across,
            side_model.nip_half_span_m, sc.contact.platen_drag_n,
            1.0 if plant.nips.physical else 0.0, sheet.width, sheet.half_length,
            sc.sheet.thickness_m, side_model.sigma, sc.simulation.control_period_s,
        )  # fmt: skip
        self.prm[P_C_LOCAL:] = sheet.c_local
        if side_model.wheel_radius_m != sc.mechanism.wheel_radius_m:
            raise ModelError("the side-by-side's model has another wheel radius")
        self.bodies = sheet.bodies.astype(np.int64)
        self.is_sheet = sheet.is_sheet_geom
        self.rootid = m.body_rootid.astype(np.int64)
        self.n_sub = plant.n_substeps
        self.inertia = plant.inertia.copy()
        # MjData's fixed arrays, viewed once (the efc and contact arrays move every step).
        self.qpos, self.qvel, self.ctrl = d.qpos, d.qvel, d.ctrl
        self.xpos, self.xquat, self.cvel = d.xpos, d.xquat, d.cvel
        self.xmat, self.subtree_com, self.xfrc = d.xmat, d.subtree_com, d.xfrc_applied
        self.warnings = d.warning.number
        # The plant's state at t = 0, taken over.
        self.tg, self.ff = plant.targets, plant.feedforward
        if scratch:
            self.tg, self.ff = self.tg.copy(), self.ff.copy()
        self.ist = np.full(S_HINT + 2, -1, dtype=np.int64)
        # The nips' rows and law state: the plant's own arrays (`NipRows`), which the kernels
        # of `twin.plants.mujoco.nip_law` move on (copies on a scratch run).
        rows = plant.nips
        own = (lambda a: a.copy()) if scratch else (lambda a: a)
        self.count, self.rows_c, self.rows_k = own(rows.count), own(rows.rows_c), own(rows.rows_k)
        self.rows_a, self.rows_rot = own(rows.rows_a), own(rows.rows_rot)
        self.rows_depth, self.rows_pos = own(rows.rows_depth), own(rows.rows_pos)
        self.law, self.state, self.forces = rows.prm, own(rows.state), own(rows.forces_n)
        self.wheel_geom, self.steer_qpos, self.roll_dof = (
            rows.wheel_geom,
            rows.steer_qpos,
            rows.roll_dof,
        )
        self.acc = np.zeros(10)
        self.side = np.zeros(10)
        self.side[0:4], self.side[4:8] = plant.side.analytic, plant.side.reconstruction
        self.side[8:10] = plant.side.steer
        self._vel6 = np.zeros(6)
        #: Where MjData's moving fields lie (checked on this data) and MuJoCo's own step
        #: functions, for `period`; without a layout that reads back, a sparse constraint
        #: Jacobian or the library's step functions (found beside the bindings, as a Linux
        #: shared object), every period is stepped from Python.
        layout = raw.DataLayout.for_data(m, d) if d.efc_J.shape[0] == d.nefc * m.nv else None
        try:
            self.functions = np.array(raw.step_functions(), dtype=np.int64)
        except (ModelError, OSError):
            self.functions, layout = np.zeros(2, dtype=np.int64), None
        self.layout_offsets = None if layout is None else layout.offsets
        self.addresses = (raw.address(m), raw.address(d))  # the raw model and data

    def warm_up(self) -> None:
        """Load every kernel (numba's cache: ~0.5 s, once a process) with a period on a copy
        of the plant, so that the run's wall time is the loop's alone."""
        scratch = CompiledTwin(self.plant, scratch=True)
        table = SampleTable(2, TWIN_SAMPLE_LAYOUT, scene=True, bools=TWIN_SAMPLE_FLAGS)
        scratch.measure(0, table, advance=False)
        scratch.step(np.zeros(4))
        scratch.measure(1, table, advance=True)

    def whole_run(self) -> None:
        """None: the twin runs period by period (its recorder and Ctrl-C are served between
        periods)."""
        return None

    def measure(self, i: int, table: SampleTable, advance: bool) -> None:
        d = self.d
        status = measure_row(
            i, float(d.time), advance, self.idx, self.prm, self.qpos, self.qvel, self.xpos,
            self.xmat, self.xquat, self.cvel, self.subtree_com, self.rootid, self.bodies,
            d.efc_vel, self.warnings, self.ist, self.count, self.rows_k, self.rows_a,
            self.rows_rot, self.rows_depth, self.forces, self.state, self.acc, float(self.n_sub),
            self.side, table.values, table.section_rows(self.n_strips),
        )  # fmt: skip
        if status != OK:
            self._raise(status)

    def sheet_geometry(self, p: FloatArray) -> Any:
        """The plant's strips as `[sensing]`'s sensors see them (the same MjData)."""
        return self.plant.sheet_geometry(p)

    def hold(self, u: FloatArray) -> None:
        """The command held over the next period: its feedforward torques I u."""
        self.ff[:] = self.inertia * u

    def finish(self, own: dict[str, Any], wall_s: float) -> Any:
        return self.plant.finish(own, wall_s)

    def step(self, u: FloatArray) -> None:
        """One control period with u held (`MujocoPlant.step` up to its measurement): one
        compiled call (`period`), while MuJoCo's arena has room to spare (`ARENA_SHARE`):
        else from Python (`step_from_python`), where MuJoCo's error for an arena or stack that
        ran out is the run's error (in `period` its default handler would end the process);
        from Python too where MjData's layout was not found (`raw.DataLayout.for_data`)."""
        d = self.d
        if self.layout_offsets is None or d.maxuse_arena + d.maxuse_stack > ARENA_SHARE * d.narena:
            self.step_from_python(u)
            return
        self.plant.fresh = False  # stepped: a later `start` resets it
        status = period(
            self.functions, self.addresses[0], self.addresses[1], self.layout_offsets, self.n_sub,
            self.m.nv, u, self.tg, self.ff, self.ctrl, self.idx, self.prm, self.bodies, self.cvel,
            self.xpos, self.xmat, self.subtree_com, self.rootid, self.xfrc, self._vel6,
            self.warnings, self.qpos, self.qvel, self.is_sheet, self.wheel_geom, self.steer_qpos,
            self.roll_dof, self.law, self.state, self.forces, self.ist, self.count, self.rows_c,
            self.rows_k, self.rows_a, self.rows_rot, self.rows_depth, self.rows_pos, self.acc,
        )  # fmt: skip
        if status != OK:
            self._raise(status)

    def step_from_python(self, u: FloatArray) -> None:
        """`step` with its physics steps ordered from Python through the bindings: `step`'s
        fallback, and the reference `period` is tested equal to."""
        self.plant.fresh = False
        m, d = self.m, self.d
        for _ in range(self.n_sub):
            before_step(u, self.tg, self.ff, self.ctrl, self.idx, self.prm, self.bodies,
                        self.cvel, self.xpos, self.subtree_com, self.rootid, self.xfrc,
                        self._vel6)  # fmt: skip
            mujoco.mj_step2(m, d)
            status = step_solved(self.warnings, d.efc_force, self.count, self.rows_k,
                                 self.rows_a, self.rows_rot, self.qvel, self.roll_dof, self.law,
                                 self.state, self.forces)  # fmt: skip
            if status != OK:
                self._raise(status)
            mujoco.mj_step1(m, d)
            contact = d.contact
            status = step_rows(
                contact.geom, contact.dim, contact.efc_address, contact.frame, contact.dist,
                contact.pos, contact.friction, contact.mu, self.is_sheet, self.wheel_geom,
                self.steer_qpos, self.roll_dof, self.qpos, self.qvel, d.efc_J, m.nv, d.efc_vel,
                d.efc_aref, d.efc_R, d.efc_D, self.law, self.state, self.count, self.rows_c,
                self.rows_k, self.rows_a, self.rows_rot, self.rows_depth, self.rows_pos,
            )  # fmt: skip
            if status != OK:
                self._raise(status)
            status = after_step(
                self.idx, self.prm, self.qpos, self.qvel, self.xpos, self.xmat, self.cvel,
                self.subtree_com, self.rootid, self.bodies, d.efc_vel, self.ist, self.count,
                self.rows_k, self.rows_a, self.rows_rot, self.rows_depth, self.rows_pos, self.acc,
            )  # fmt: skip
            if status != OK:
                self._raise(status)

    def _raise(self, status: int) -> None:
        plant, d = self.plant, self.d
        if status in (WARNING, NON_FINITE_STATE):
            plant.check_health()  # raises, naming the warnings or the non-finite state
            raise SimulationError(f"the compiled backend stopped ({Status(status).name})",
                                  time_s=d.time)  # fmt: skip
        if status == BAD_CONDIM:
            raise ModelError("a wheel-sheet contact has condim != 3: the nips need condim 3")
        if status == TOO_MANY_ROWS:
            raise ModelError(f"more than {MAX_ROWS} wheel-sheet contacts")
        k = 0 if status == NO_SHEET_AT_NIP1 else 1
        body = self.idx[I_WHEEL_BODY, k]
        point = d.xpos[body] - np.array([0.0, 0.0, self.prm[P_R]])
        raise missing(point, float(d.time))
