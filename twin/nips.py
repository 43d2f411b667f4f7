"""The nips' contacts inside MuJoCo: which constraint rows are a wheel pressing on the sheet,
the wheel-heading frame they are expressed in, the creep law mapped onto them, and what they
measure (forces and slip at the contact point).

**The heading frame.** MuJoCo picks each contact's tangent axes itself (for a wheel on the
sheet: world y and x). After every `mj_step1` the two friction rows of every wheel-sheet
contact are rotated about the contact normal onto the wheel's heading: row 1 along
j_k = (sin phi_k, cos phi_k), row 2 across, i_k = (cos phi_k, -sin phi_k), both reading the
sheet's velocity minus the wheel's at the contact point. The elliptic cone is isotropic, so the
rotation changes nothing MuJoCo computes; it lets each direction carry its own creep law, and
makes `efc_vel` and `efc_force` of those rows the slip and the traction along and across the
heading, at the point where MuJoCo puts the contact (mid-penetration), not at the wheel's
lowest point. (Constraint islands are disabled in `models/scene.xml`: with them MuJoCo keeps a
transposed copy of the Jacobian that the Python bindings cannot update.)

**The creep law** (`contact.creep = "physical"`). A rolling nip's tangential force is
F = K x creepage, creepage = slip speed at the contact / rolling speed V = r |th_dot|, up to
the Coulomb cone mu N, then it slides (linear Kalker theory; K from `twin.contact_theory`).
MuJoCo's elliptic friction rows have no position term: their reference acceleration is
-b v, so a steady force F on a row gives a steady slip v = kappa F with kappa = R / b under the
implicitfast and Euler integrators (R = the row's `efc_R`: (1 - imp)/imp x A_ii / impratio).
Setting b = K R / V on each row every physics step makes kappa = V / K exactly: slip = F V / K,
i.e. creepage = F / K, in each direction with its own K, and, because V is re-read every step,
creep vanishes as the rolling speed does, as a roller's does. The creep builds up with a time
constant of about 1 / b = V / (K R) (a relaxation length V^2 / (K R), 0.1-3 mm here).

The stiffest creep the mapping can give is b = 1/h (the row's velocity error removed in one
step, as MuJoCo's own stiffest friction does): K_max = V / (R h). Where a wheel rolls so slowly
that the scenario's K would need more, b is held at 1/h (creep softer than stated) and the step
is counted (`saturated_fraction` in the summary). R falls as 1 / impratio, so the scenario's
impratio, when not stated, is the smallest >= 1 that reaches its stiffer K down to
`REACH_SPEED_FRACTION` of its initial speed (`auto_impratio`).

Not modelled: spin creep (the contact patch turned by a steering rate; about 0.025 N m x
(phidot / V) of lateral force for this contact size) and the saturating Vermeulen-Johnson curve
between the linear law and the cone: the law is linear up to mu N, then Coulomb sliding.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from twin.config import CreepMode, Scenario
from twin.errors import ModelError
from twin.names import ModelIds

FloatArray = NDArray[np.float64]
_IDENTITY = np.eye(2)

#: A contact whose friction force reaches this fraction of mu N is on the cone: sliding.
SLIDING_FRACTION = 0.99
#: A nip whose normal force falls below this fraction of its load has lost contact.
LOST_CONTACT_FRACTION = 0.1
#: `auto_impratio` makes the stated K reachable down to this fraction of the initial speed
#: (the paper scenario's slowest wheel turns at 0.4 of it).
REACH_SPEED_FRACTION = 0.4


def auto_impratio(k_stiffest_n: float, r_at_impratio_1: float, timestep_s: float,
                  speed_m_s: float) -> float:  # fmt: skip
    """The smallest impratio >= 1 with which b = K R / V stays within 1/h for V down to
    `REACH_SPEED_FRACTION` of speed_m_s: impratio = K R_1 h / V_low (R = R_1 / impratio)."""
    v_low = REACH_SPEED_FRACTION * speed_m_s
    return max(1.0, k_stiffest_n * r_at_impratio_1 * timestep_s / v_low)


def reach_n(r_friction: float, timestep_s: float, speed_m_s: float) -> float:
    """The stiffest creep coefficient the mapping reaches at rolling speed V: V / (R h)."""
    return speed_m_s / (r_friction * timestep_s)


@dataclass(frozen=True)
class NipForces:
    """What the wheel-sheet contacts of each nip carry over the last physics step, (2,) each:
    summed over the wheel's contacts with the sheet (two while it crosses a strip hinge)."""

    normal_n: FloatArray
    along_n: FloatArray  # traction on the sheet along the heading j_k
    across_n: FloatArray  # ... along i_k

    @property
    def tangential_n(self) -> FloatArray:
        return np.sqrt(self.along_n * self.along_n + self.across_n * self.across_n)


class NipRows:
    """The efc rows of the wheel-sheet contacts, re-found after every `mj_step1`."""

    def __init__(self, model: mujoco.MjModel, scenario: Scenario, ids: ModelIds,
                 sheet_touches: Callable[[Any], NDArray[np.bool_]]) -> None:  # fmt: skip
        self.model = model
        self.physical = scenario.contact.creep is CreepMode.PHYSICAL
        self.k_along, self.k_across = scenario.contact.creep_coefficients_n()
        self.radius_m = scenario.mechanism.wheel_radius_m
        self._wheel_geoms = np.array([n.wheel_geom for n in ids.nips])
        self._steer_qpos = [n.steer_qpos for n in ids.nips]
        self._roll_dof = [n.roll_dof for n in ids.nips]
        self._touches = sheet_touches  # callable(d.contact) -> (ncon,) bool
        self._nv = model.nv
        #: (nip index, first efc row, the 2 x 2 map from the contact's friction rows to
        #: (along, across), identity once the rows are rotated) of each wheel-sheet contact.
        self.rows: list[tuple[int, int, FloatArray]] = []
        self._depth: list[float] = []  # each contact's penetration, m: its weight in `slip`
        self._pos: list[FloatArray] = []  # each contact's point (MuJoCo's: mid-penetration)
        self.saturated_steps = 0
        self.updated_steps = 0
        # Rotating the rows needs the dense Jacobian (MuJoCo keeps a transposed copy of a
        # sparse one, and of a dense one with islands, that Python cannot update). Without it
        # (the shell sheet, ~1000 dofs) solver creep is read through the map instead.
        self.rotate = not mujoco.mj_isSparse(model)
        if not model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_ISLAND:
            raise ModelError("the nip rows need constraint islands disabled (models/scene.xml)")
        if self.physical and not self.rotate:
            raise ModelError(
                f"physical creep needs a dense constraint Jacobian (nv < 60, the model has "
                f"{model.nv} dofs): use contact.creep = 'solver'"
            )

    def update(self, data: mujoco.MjData, rotate: bool = True) -> None:
        """After `mj_step1` (or `mj_forward`): rotate the wheel-sheet friction rows onto the
        headings and, for physical creep, set their damping from the creep law; then recompute
        the rows' velocities and reference accelerations (`mj_referenceConstraint`). With
        `rotate` false only find the rows (to read what `mj_forward` solved)."""
        rotate = rotate and self.rotate
        d = data
        self.rows = []
        self._depth = []
        self._pos = []
        if d.ncon == 0:
            return
        pairs = d.contact.geom  # (ncon, 2)
        on_sheet = self._touches(d.contact)
        jac = d.efc_J.reshape(-1, self._nv) if d.nefc and rotate else None
        h = self.model.opt.timestep
        b_max = 1.0 / h
        for c in np.flatnonzero(on_sheet & np.isin(pairs, self._wheel_geoms).any(axis=1)):
            contact = d.contact[int(c)]
            if contact.dim != 3 or contact.efc_address < 0:
                raise ModelError(
                    f"a wheel-sheet contact has condim {contact.dim}: the nips need condim 3"
                )
            wheel_first = pairs[c, 0] in self._wheel_geoms
            k = int(np.flatnonzero(self._wheel_geoms == pairs[c, 0 if wheel_first else 1])[0])
            a = int(contact.efc_address)
            sign = 1.0 if wheel_first else -1.0  # rows then read sheet minus wheel
            frame = contact.frame
            psi = d.qpos[self._steer_qpos[k]]
            s, co = math.sin(psi), math.cos(psi)
            # Heading j = (s, co, 0) and i = (co, -s, 0) projected onto the tangent axes.
            ja, jb = s * frame[3] + co * frame[4], s * frame[6] + co * frame[7]
            norm = math.sqrt(ja * ja + jb * jb)  # not hypot: numba's differs in the last bit
            ja, jb = ja / norm, jb / norm
            ia, ib = -jb, ja
            if ia * (co * frame[3] - s * frame[4]) + ib * (co * frame[6] - s * frame[7]) < 0.0:
                ia, ib = jb, -ja
            rotation = sign * np.array([[ja, jb], [ia, ib]])
            self._depth.append(max(-float(contact.dist), 1e-12))
            self._pos.append(contact.pos.copy())
            if not rotate:
                self.rows.append((k, a, rotation))
                continue
            assert jac is not None
            j1, j2 = jac[a + 1].copy(), jac[a + 2].copy()
            jac[a + 1] = rotation[0, 0] * j1 + rotation[0, 1] * j2
            jac[a + 2] = rotation[1, 0] * j1 + rotation[1, 1] * j2
            self.rows.append((k, a, _IDENTITY))
            if self.physical:
                speed = self.radius_m * abs(d.qvel[self._roll_dof[k]])
                for row, stiffness in ((a + 1, self.k_along), (a + 2, self.k_across)):
                    b = stiffness * d.efc_R[row] / speed if speed > 0.0 else math.inf
                    if b > b_max:
                        b = b_max
                        self.saturated_steps += 1
                    d.efc_KBIP[row, 1] = b
                self.updated_steps += 2
        if rotate:
            mujoco.mj_referenceConstraint(self.model, d)

    def forces(self, data: mujoco.MjData) -> NipForces:
        """After `mj_step2`: the force each nip's contacts carry (the step's solution)."""
        normal, along, across = np.zeros(2), np.zeros(2), np.zeros(2)
        f = data.efc_force
        for k, a, rotation in self.rows:
            normal[k] += f[a]
            along[k] += rotation[0, 0] * f[a + 1] + rotation[0, 1] * f[a + 2]
            across[k] += rotation[1, 0] * f[a + 1] + rotation[1, 1] * f[a + 2]
        return NipForces(normal, along, across)

    def slip(self, data: mujoco.MjData) -> tuple[FloatArray, FloatArray]:
        """(along, across), (2,) each: the sheet's velocity minus the wheel's at each nip's
        contact point, m/s, the penetration-weighted mean over its contacts (the rows'
        `efc_vel` at the current state; 0 for a nip with no contact). Not weighted by force:
        after `mj_step1` the rows' forces are not yet computed (`efc_force` is stale memory)."""
        along, across, weight = np.zeros(2), np.zeros(2), np.zeros(2)
        v = data.efc_vel
        for (k, a, rotation), w in zip(self.rows, self._depth, strict=True):
            along[k] += w * (rotation[0, 0] * v[a + 1] + rotation[0, 1] * v[a + 2])
            across[k] += w * (rotation[1, 0] * v[a + 1] + rotation[1, 1] * v[a + 2])
            weight[k] += w
        held = weight > 0.0
        along[held] /= weight[held]
        across[held] /= weight[held]
        return along, across

    def contact_points(self, fallback: FloatArray) -> FloatArray:
        """(2, 3) each nip's contact point, the penetration-weighted mean over its contacts;
        `fallback` (2, 3) for a nip with none."""
        points, weight = np.zeros((2, 3)), np.zeros(2)
        for (k, _, _), w, pos in zip(self.rows, self._depth, self._pos, strict=True):
            points[k] += w * pos
            weight[k] += w
        held = weight > 0.0
        points[held] /= weight[held, None]
        points[~held] = fallback[~held]
        return points

    def contact_counts(self) -> NDArray[np.int_]:
        """(2,) how many contacts each wheel has with the sheet now (2 on a strip hinge)."""
        counts = np.zeros(2, dtype=int)
        for k, _, _ in self.rows:
            counts[k] += 1
        return counts

    def friction_r(self, data: mujoco.MjData) -> float:
        """The smallest friction-row R of the nips now (what limits the mapping's reach)."""
        values = [float(data.efc_R[a + j]) for _, a, _ in self.rows for j in (1, 2)]
        if not values:
            raise ModelError("no wheel touches the sheet: the nips cannot be loaded")
        return min(values)

    @property
    def saturated_fraction(self) -> float:
        return self.saturated_steps / self.updated_steps if self.updated_steps else 0.0
