"""The nips' contact law, written once: kernels over MuJoCo's contact and constraint arrays
(`twin.core.kernel`), run in Python by the reference plant (`twin.plants.mujoco.nips.NipRows`) and
compiled by the
fast path (`twin.plants.mujoco.compiled`). No mujoco here: the callers hand over MjData's arrays.

**The rows.** After every `mj_step1` the two friction rows of each wheel-sheet contact are
rotated about the contact normal onto the wheel's heading (`find_rows`): row 1 along
j_k = (sin phi_k, cos phi_k), row 2 across, i_k = (cos phi_k, -sin phi_k), both reading the
sheet's velocity minus the wheel's at MuJoCo's contact point (mid-penetration). Their Jacobian
rows, velocities and references are rotated together, so nothing MuJoCo computed is stale.

**The law** (`contact.creep = "physical"`), per nip and per direction j (along, across), with
V = r |th_dot| the rolling speed and v the slip at the contact:

    (sigma_j / V) dF_j/dt + F_j = -K_j v_j / V          (sticking, |F| < mu N)

the first-order law of rolling contact (Kalker's transient theory; tyre models' relaxation
length): the contact patch's tangential stiffness k_t,j = K_j / sigma_j in series with the
creep, a Maxwell element. F is the traction on the sheet; in steady rolling it is
K x creepage, creepage = -v / V; after a step in creepage it reaches 1 - 1/e of its new value
after rolling sigma (a time sigma / V); at rest (V = 0) the patch is a spring k_t. The cone:
|F| <= mu N_bar, N_bar the contact's normal force relaxed over the same patch,
(sigma_along / V) dN_bar/dt + N_bar = N (a change of load reaches the traction as it rolls
through the patch; a wheel crossing a strip hinge has 0.1 ms long normal-force spikes and dips
that are the strip model's, not the contact's). Past the cone the patch slides: its force is
mu N_bar in the direction of the sticking law's trial force (the return mapping of
elasto-plastic friction), until the trial falls inside the cone again.

**Its realisation in MuJoCo's solve** (`apply_law`): MuJoCo's solver makes each active row
satisfy a = aref - R f (f the row's force, a its acceleration), and the step moves the row's
velocity to v+ = v + h a. With a nip's state F (its traction after the last step) and its n
contacts sharing it, each contact's rows get

    sticking:  R_j = n (1 / (h k_t,j) + V / K_j) / h,   aref_j = (F_j / (h k_t,j) - v_j) / h
    sliding:   R_j = SOURCE_COMPLIANCE n (1 / (h k_t,j) + V / K_j) / h,  aref_j = R_j F_j / n

so that the solve is the backward-Euler step of the law, v+ = -(F+ - F) / (h k_t) - (V / K) F+
summed over the nip's contacts (F+ its new traction), or holds the sliding force. Backward
Euler is stable for any sigma, K and h, and its own lag is exactly known: a step's response
e^(-t / tau_d) with tau_d = h / ln(1 + h / tau), tau = sigma / V, i.e. tau + h / 2 to first
order (`solver_lag_s`). MuJoCo's own cone on these contacts is opened (`CONE_OPEN`, with the
friction coefficients and the regularised mu set so that MuJoCo's cone stays consistent with
the rows' R) so that it never binds while the contact is in compression: the Coulomb limit is
the law's own (`after_solve`). No solver setting enters: impratio and the friction rows'
solref are overwritten, the timestep only discretises.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from twin.core.kernel import kernel

FloatArray = NDArray[np.float64]

# Statuses of `find_rows`.
OK, BAD_CONDIM, TOO_MANY_ROWS = 0, 1, 2

# The law's parameters (`law_parameters`).
(L_H, L_R, L_MU, L_K_ALONG, L_K_ACROSS, L_KT_ALONG, L_KT_ACROSS, L_SIGMA_N,
 L_PHYSICAL) = range(9)  # fmt: skip
N_LAW_PRM = 9

# A nip's state, one row per nip (`start_state`): the traction on the sheet along and across
# the heading (the contact patch's force), the relaxed normal force N_bar, sliding (0 or 1).
F_ALONG, F_ACROSS, N_RELAXED, SLIDING = range(4)
N_NIP_STATE = 4

#: MuJoCo's friction cone on the nips' contacts is opened to this coefficient: the law's own
#: cone mu N_bar is the one that binds (a tangential force 1000 times the normal one is never
#: asked of a contact in compression).
CONE_OPEN = 1e3
#: A sliding nip's rows are this many times more compliant than the sticking law's: they hold
#: the sliding force to a part in about 1e6 of whatever the sheet does in one step.
SOURCE_COMPLIANCE = 1e3


def law_parameters(timestep_s: float, wheel_radius_m: float, friction: float,
                   creep_n: tuple[float, float], relaxation_m: tuple[float, float],
                   physical: bool) -> FloatArray:  # fmt: skip
    """The law's parameter array (`L_*`): h, r, mu, K and k_t = K / sigma per direction, the
    normal force's relaxation length (the patch's length along), and whether the law runs."""
    prm = np.zeros(N_LAW_PRM)
    prm[L_H], prm[L_R], prm[L_MU] = timestep_s, wheel_radius_m, friction
    prm[L_K_ALONG], prm[L_K_ACROSS] = creep_n
    prm[L_KT_ALONG] = creep_n[0] / relaxation_m[0]
    prm[L_KT_ACROSS] = creep_n[1] / relaxation_m[1]
    prm[L_SIGMA_N] = relaxation_m[0]
    prm[L_PHYSICAL] = 1.0 if physical else 0.0
    return prm


def rolling_equilibrium_sin(push_n: float, k_along_n: float, k_across_n: float) -> float:
    """sin(phi) of the toe-in at which a nip rolling on a sheet it pushes sideways with
    `push_n` (world x, signed) carries the material inwards as fast as its creep moves it out:
    toed in by phi the push has P sin(phi) along the heading and P cos(phi) across it, which
    creep at V P sin / K_along and V P cos / K_across, so the lateral balance is
    s = P (s^2 / K_along + (1 - s^2) / K_across) (s = sin phi): the small root of
    P (1/K_along - 1/K_across) s^2 - s + P / K_across = 0 (asin(P / K_across) when the K
    agree). NaN where there is none (the push too large for the creep to be balanced)."""
    a = push_n * (1.0 / k_along_n - 1.0 / k_across_n)
    c = push_n / k_across_n
    disc = 1.0 - 4.0 * a * c
    if disc < 0.0:
        return math.nan
    root = 2.0 * c / (1.0 + math.sqrt(disc))
    return root if abs(root) < 1.0 else math.nan


def solver_lag_s(relaxation_m: float, speed_m_s: float, timestep_s: float) -> float:
    """How much longer than sigma / V the realised law takes to reach 1 - 1/e of a step: the
    backward-Euler step's own lag, h / ln(1 + h / tau) - tau (about h / 2)."""
    tau = relaxation_m / speed_m_s
    return timestep_s / math.log1p(timestep_s / tau) - tau


@kernel
def start_state(state: FloatArray, forces: FloatArray) -> None:
    """The nips' state at t = 0 from the forces they carry (normal 2, along 2, across 2): the
    patch loaded with the traction that holds the settled sheet, sticking."""
    for k in range(2):
        state[k, F_ALONG] = forces[2 + k]
        state[k, F_ACROSS] = forces[4 + k]
        state[k, N_RELAXED] = forces[k]
        state[k, SLIDING] = 0.0


@kernel
def find_rows(geom, on_sheet, dim, efc_address, frame, dist, cpos, wheel_geom, steer_qpos,
              qpos, rotate, efc_j, nv, efc_vel, efc_aref, rows_c, rows_k, rows_a, rows_rot,
              rows_depth, rows_pos, count):  # fmt: skip
    """After `mj_step1` (or `mj_forward`): each wheel-sheet contact's rows (`on_sheet`
    (ncon,): which contacts touch the sheet) (its contact index,
    nip, first efc row, the 2 x 2 map from its friction rows to (along, across) as a row of 4,
    its penetration and point) into the rows_* arrays, their number into count[0]. With
    `rotate`, the friction rows' Jacobian (dense, nv columns), velocity and reference are
    rotated onto the heading (the map is then the identity); without, only found (to read what
    `mj_forward` solved with MuJoCo's own rows). Returns OK, BAD_CONDIM or TOO_MANY_ROWS."""
    n = 0
    count[0] = 0
    for c in range(geom.shape[0]):
        if not on_sheet[c]:
            continue
        g0, g1 = geom[c, 0], geom[c, 1]
        wheel_first = g0 == wheel_geom[0] or g0 == wheel_geom[1]
        if not (wheel_first or g1 == wheel_geom[0] or g1 == wheel_geom[1]):
            continue
        if dim[c] != 3 or efc_address[c] < 0:
            return BAD_CONDIM
        if n == rows_k.shape[0]:
            return TOO_MANY_ROWS
        wheel = g0 if wheel_first else g1
        k = 0 if wheel == wheel_geom[0] else 1
        a = efc_address[c]
        sign = 1.0 if wheel_first else -1.0  # the rows then read sheet minus wheel
        f = frame[c]
        psi = qpos[steer_qpos[k]]
        s, co = math.sin(psi), math.cos(psi)
        # The heading j = (s, co, 0) and i = (co, -s, 0) projected onto the tangent axes.
        ja, jb = s * f[3] + co * f[4], s * f[6] + co * f[7]
        norm = math.sqrt(ja * ja + jb * jb)
        ja, jb = ja / norm, jb / norm
        ia, ib = -jb, ja
        if ia * (co * f[3] - s * f[4]) + ib * (co * f[6] - s * f[7]) < 0.0:
            ia, ib = jb, -ja
        r00, r01, r10, r11 = sign * ja, sign * jb, sign * ia, sign * ib
        rows_c[n], rows_k[n], rows_a[n] = c, k, a
        rows_depth[n] = max(-dist[c], 1e-12)
        for j in range(3):
            rows_pos[n, j] = cpos[c, j]
        if rotate:
            o1, o2 = (a + 1) * nv, (a + 2) * nv
            for j in range(nv):
                j1, j2 = efc_j[o1 + j], efc_j[o2 + j]
                efc_j[o1 + j] = r00 * j1 + r01 * j2
                efc_j[o2 + j] = r10 * j1 + r11 * j2
            v1, v2 = efc_vel[a + 1], efc_vel[a + 2]
            efc_vel[a + 1], efc_vel[a + 2] = r00 * v1 + r01 * v2, r10 * v1 + r11 * v2
            v1, v2 = efc_aref[a + 1], efc_aref[a + 2]
            efc_aref[a + 1], efc_aref[a + 2] = r00 * v1 + r01 * v2, r10 * v1 + r11 * v2
            r00, r01, r10, r11 = 1.0, 0.0, 0.0, 1.0
        rows_rot[n, 0], rows_rot[n, 1], rows_rot[n, 2], rows_rot[n, 3] = r00, r01, r10, r11
        n += 1
    count[0] = n
    return OK


@kernel
def nip_slip(count, rows_k, rows_a, rows_rot, rows_depth, efc_vel, along, across, weight):
    """Each nip's slip (sheet minus wheel at its contact point, along and across the heading,
    (2,) each), the penetration-weighted mean over its contacts; 0 for a nip with none.
    `weight` (2,) receives each nip's summed penetration (0: no contact)."""
    for k in range(2):
        along[k], across[k], weight[k] = 0.0, 0.0, 0.0
    for c in range(count[0]):
        k, a, w = rows_k[c], rows_a[c], rows_depth[c]
        rot = rows_rot[c]
        along[k] += w * (rot[0] * efc_vel[a + 1] + rot[1] * efc_vel[a + 2])
        across[k] += w * (rot[2] * efc_vel[a + 1] + rot[3] * efc_vel[a + 2])
        weight[k] += w
    for k in range(2):
        if weight[k] > 0.0:
            along[k] /= weight[k]
            across[k] /= weight[k]


@kernel
def apply_law(count, rows_c, rows_k, rows_a, rows_rot, rows_depth, qvel, roll_dof, prm, state,
              efc_vel, efc_aref, efc_r, efc_d, friction, mu):  # fmt: skip
    """After `find_rows` (rotated): each nip's sliding state checked against the trial of the
    sticking law (return mapping), then its contacts' friction rows set to the law's step
    (module docstring): R, D = 1 / R and aref per row, and MuJoCo's cone opened."""
    h = prm[L_H]
    slip = np.zeros((2, 2))
    weight = np.zeros(2)
    nip_slip(count, rows_k, rows_a, rows_rot, rows_depth, efc_vel, slip[0], slip[1], weight)
    contacts = np.zeros(2)
    for c in range(count[0]):
        contacts[rows_k[c]] += 1.0
    k_creep = (prm[L_K_ALONG], prm[L_K_ACROSS])
    k_patch = (prm[L_KT_ALONG], prm[L_KT_ACROSS])
    speed = np.zeros(2)
    for k in range(2):
        speed[k] = prm[L_R] * abs(qvel[roll_dof[k]])
        if contacts[k] == 0.0:  # the wheel is off the sheet: its patch unloads
            state[k, F_ALONG], state[k, F_ACROSS], state[k, SLIDING] = 0.0, 0.0, 0.0
            continue
        if state[k, SLIDING] > 0.0:
            t0, t1 = 0.0, 0.0
            for j in range(2):
                spring = 1.0 / (h * k_patch[j])
                trial = (state[k, j] * spring - slip[j, k]) / (spring + speed[k] / k_creep[j])
                if j == 0:
                    t0 = trial
                else:
                    t1 = trial
            size = math.sqrt(t0 * t0 + t1 * t1)
            cone = prm[L_MU] * state[k, N_RELAXED]
            if size <= cone:
                state[k, F_ALONG], state[k, F_ACROSS], state[k, SLIDING] = t0, t1, 0.0
            else:
                scale = cone / size
                state[k, F_ALONG], state[k, F_ACROSS] = t0 * scale, t1 * scale
    for c in range(count[0]):
        k, a = rows_k[c], rows_a[c]
        n = contacts[k]
        for j in range(2):
            row = a + 1 + j
            spring = 1.0 / (h * k_patch[j])
            compliance = n * (spring + speed[k] / k_creep[j])
            if state[k, SLIDING] > 0.0:
                compliance *= SOURCE_COMPLIANCE
                efc_aref[row] = compliance / h * state[k, j] / n
            else:
                efc_aref[row] = (state[k, j] * spring - efc_vel[row]) / h
            efc_r[row] = compliance / h
            efc_d[row] = h / compliance
        con = rows_c[c]
        r0, r1, r2 = efc_r[a], efc_r[a + 1], efc_r[a + 2]
        # MuJoCo's elliptic cone is consistent with the rows' R when R_j friction_j^2 is the
        # same for every friction row and mu = friction_1 sqrt(R_1 / R_0).
        friction[con, 0] = CONE_OPEN
        friction[con, 1] = CONE_OPEN * math.sqrt(r1 / r2)
        mu[con] = CONE_OPEN * math.sqrt(r1 / r0)


@kernel
def sum_forces(efc_force, count, rows_k, rows_a, rows_rot, forces, contacts):
    """The forces each nip's contacts carry (the last solve's): normal 2, along 2, across 2
    (traction on the sheet) into `forces`, each nip's number of contacts into `contacts`."""
    for j in range(6):
        forces[j] = 0.0
    contacts[0], contacts[1] = 0.0, 0.0
    for c in range(count[0]):
        k, a = rows_k[c], rows_a[c]
        rot = rows_rot[c]
        forces[k] += efc_force[a]
        forces[2 + k] += rot[0] * efc_force[a + 1] + rot[1] * efc_force[a + 2]
        forces[4 + k] += rot[2] * efc_force[a + 1] + rot[3] * efc_force[a + 2]
        contacts[k] += 1.0


@kernel
def after_solve(efc_force, count, rows_k, rows_a, rows_rot, qvel, roll_dof, prm, state, forces):
    """After `mj_step2`: the forces of the step (`sum_forces`) and, for the physical law, the
    nips' state: the new traction is the patch's force, the normal force relaxed into N_bar,
    and a sticking nip whose traction left the cone mu N_bar slides from here (on the cone)."""
    contacts = np.zeros(2)
    sum_forces(efc_force, count, rows_k, rows_a, rows_rot, forces, contacts)
    if prm[L_PHYSICAL] == 0.0:
        return
    h = prm[L_H]
    for k in range(2):
        speed = prm[L_R] * abs(qvel[roll_dof[k]])
        relax = h * speed / (prm[L_SIGMA_N] + h * speed)
        state[k, N_RELAXED] += relax * (forces[k] - state[k, N_RELAXED])
        if contacts[k] == 0.0:
            continue
        cone = prm[L_MU] * state[k, N_RELAXED]
        if state[k, SLIDING] > 0.0:  # it held its sliding force; the cone may have moved
            fa, fc = state[k, F_ALONG], state[k, F_ACROSS]
            size = math.sqrt(fa * fa + fc * fc)  # not ** 2: numba's and CPython's pow differ
            scale = cone / size if size > 0.0 else 0.0
            state[k, F_ALONG] *= scale
            state[k, F_ACROSS] *= scale
            continue
        fa, fc = forces[2 + k], forces[4 + k]
        size = math.sqrt(fa * fa + fc * fc)
        if size <= cone:
            state[k, F_ALONG], state[k, F_ACROSS] = fa, fc
        else:
            scale = cone / size
            state[k, F_ALONG], state[k, F_ACROSS] = fa * scale, fc * scale
            state[k, SLIDING] = 1.0
