"""The nips' contacts inside MuJoCo: which constraint rows are a wheel pressing on the sheet,
the nips' contact law applied to them, and what they measure (forces and slip at the contact
point).

The arithmetic is `twin.plants.mujoco.nip_law`'s kernels, written once: this class runs them in
Python for the reference backend and holds their arrays, which the compiled backend
(`twin.plants.mujoco.compiled`) hands to the same kernels compiled.

**The heading frame.** MuJoCo picks each contact's tangent axes itself (for a wheel on the
sheet: world y and x); after every `mj_step1` the two friction rows of every wheel-sheet
contact are rotated about the contact normal onto the wheel's heading (`twin.plants.mujoco.nip_law.
find_rows`), so that `efc_vel` and `efc_force` of those rows are the slip and the traction
along and across the heading, at MuJoCo's contact point (mid-penetration), and each direction
can carry its own law. The rotation needs the dense constraint Jacobian (`models/scene.xml`
forces it for the strip sheet) and constraint islands disabled (with them MuJoCo keeps a
transposed copy that the bindings cannot update).

**The law** (`contact.creep = "physical"`): the first-order law of rolling contact with the
Coulomb cone, realised in the rows' regularisation and reference (`twin.plants.mujoco.nip_law`).
With `contact.creep = "solver"` the rows are rotated only and MuJoCo's own soft friction acts.

Not modelled: spin creep (the contact patch turned by a steering rate; about 0.025 N m x
(phidot / V) of lateral force for this contact size) and the saturating Vermeulen-Johnson curve
between the linear law and the cone: the law is linear up to mu N_bar, then sliding.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from twin.config import CreepMode, Scenario
from twin.core.errors import ModelError
from twin.plants.mujoco import nip_law
from twin.plants.mujoco.names import ModelIds

FloatArray = NDArray[np.float64]

#: A nip with MuJoCo's own friction whose friction force reaches this fraction of mu N is on
#: the cone: sliding (the physical law knows when it slides).
SLIDING_FRACTION = 0.99
#: A nip whose normal force falls below this fraction of its load has lost contact.
LOST_CONTACT_FRACTION = 0.1
#: Most wheel-sheet contacts the rows hold (two a wheel while it crosses a strip hinge).
MAX_ROWS = 16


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

    @classmethod
    def of(cls, forces: FloatArray) -> NipForces:
        """From the kernels' layout (normal 2, along 2, across 2)."""
        return cls(forces[0:2].copy(), forces[2:4].copy(), forces[4:6].copy())


class NipRows:
    """The efc rows of the wheel-sheet contacts, re-found after every `mj_step1`, with the
    nips' law state. Its arrays (`rows_*`, `count`, `prm`, `state`, `forces`) are what the
    kernels of `twin.plants.mujoco.nip_law` read and write."""

    def __init__(self, model: mujoco.MjModel, scenario: Scenario, ids: ModelIds,
                 sheet_touches: Callable[[Any], NDArray[np.bool_]]) -> None:  # fmt: skip
        self.model = model
        contact = scenario.contact
        self.physical = contact.creep is CreepMode.PHYSICAL
        self.k_along, self.k_across = contact.creep_coefficients_n()
        self.sigma_along, self.sigma_across = contact.relaxation_lengths_m()
        self.radius_m = scenario.mechanism.wheel_radius_m
        self.wheel_geom = np.array([n.wheel_geom for n in ids.nips], dtype=np.int64)
        self.steer_qpos = np.array([n.steer_qpos for n in ids.nips], dtype=np.int64)
        self.roll_dof = np.array([n.roll_dof for n in ids.nips], dtype=np.int64)
        self._touches = sheet_touches  # callable(d.contact) -> (ncon,) bool
        self.prm = nip_law.law_parameters(
            model.opt.timestep, self.radius_m, contact.wheel_friction,
            (self.k_along, self.k_across), (self.sigma_along, self.sigma_across), self.physical,
        )  # fmt: skip
        self.state = np.zeros((2, nip_law.N_NIP_STATE))
        self.forces_n = np.zeros(6)  # the last step's: normal 2, along 2, across 2
        self.rows_c = np.zeros(MAX_ROWS, dtype=np.int64)
        self.rows_k = np.zeros(MAX_ROWS, dtype=np.int64)
        self.rows_a = np.zeros(MAX_ROWS, dtype=np.int64)
        self.rows_rot = np.zeros((MAX_ROWS, 4))
        self.rows_depth = np.zeros(MAX_ROWS)
        self.rows_pos = np.zeros((MAX_ROWS, 3))
        self.count = np.zeros(1, dtype=np.int64)
        self._contacts = np.zeros(2)
        self.rotate = not mujoco.mj_isSparse(model)
        if not model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_ISLAND:
            raise ModelError("the nip rows need constraint islands disabled (models/scene.xml)")
        if self.physical and not self.rotate:
            raise ModelError(
                f"physical creep needs a dense constraint Jacobian (the model of {model.nv} dofs "
                f"is sparse): use contact.creep = 'solver'"
            )

    def update(self, data: mujoco.MjData, rotate: bool = True) -> None:
        """After `mj_step1` (or `mj_forward`): find the rows, rotate them onto the headings
        and, for physical creep, set them to the law's step. With `rotate` false only find
        them (to read what `mj_forward` solved with MuJoCo's own rows)."""
        d = data
        rotate = rotate and self.rotate
        contact = d.contact
        status = nip_law.find_rows(
            contact.geom, self._touches(contact), contact.dim, contact.efc_address,
            contact.frame, contact.dist, contact.pos, self.wheel_geom, self.steer_qpos, d.qpos,
            rotate, d.efc_J, self.model.nv, d.efc_vel, d.efc_aref, self.rows_c, self.rows_k,
            self.rows_a, self.rows_rot, self.rows_depth, self.rows_pos, self.count,
        )  # fmt: skip
        if status == nip_law.BAD_CONDIM:
            raise ModelError("a wheel-sheet contact has condim != 3: the nips need condim 3")
        if status == nip_law.TOO_MANY_ROWS:
            raise ModelError(f"more than {MAX_ROWS} wheel-sheet contacts")
        if rotate and self.physical:
            nip_law.apply_law(
                self.count, self.rows_c, self.rows_k, self.rows_a, self.rows_rot,
                self.rows_depth, d.qvel, self.roll_dof, self.prm, self.state, d.efc_vel,
                d.efc_aref, d.efc_R, d.efc_D, contact.friction, contact.mu,
            )  # fmt: skip

    def after_solve(self, data: mujoco.MjData) -> NipForces:
        """After `mj_step2`: the forces of the step, and the law's state moved on."""
        nip_law.after_solve(
            data.efc_force, self.count, self.rows_k, self.rows_a, self.rows_rot, data.qvel,
            self.roll_dof, self.prm, self.state, self.forces_n,
        )  # fmt: skip
        return NipForces.of(self.forces_n)

    def start(self, forces: NipForces) -> None:
        """The law's state at t = 0: the patches loaded with the forces that hold the sheet."""
        self.forces_n[:] = np.concatenate([forces.normal_n, forces.along_n, forces.across_n])
        nip_law.start_state(self.state, self.forces_n)

    def forces(self, data: mujoco.MjData) -> NipForces:
        """The force each nip's contacts carry in the data's last solve (no state moved)."""
        out = np.zeros(6)
        nip_law.sum_forces(data.efc_force, self.count, self.rows_k, self.rows_a, self.rows_rot,
                           out, self._contacts)  # fmt: skip
        return NipForces.of(out)

    @property
    def sliding(self) -> NDArray[np.bool_]:
        """(2,) which nips slide under the physical law now."""
        return self.state[:, nip_law.SLIDING] > 0.0

    @property
    def rows(self) -> list[tuple[int, int]]:
        """(nip, first efc row) of each wheel-sheet contact found last."""
        n = int(self.count[0])
        return [(int(k), int(a)) for k, a in zip(self.rows_k[:n], self.rows_a[:n], strict=True)]

    def slip(self, data: mujoco.MjData) -> tuple[FloatArray, FloatArray]:
        """(along, across), (2,) each: the sheet's velocity minus the wheel's at each nip's
        contact point, m/s, the penetration-weighted mean over its contacts (the rows'
        `efc_vel` at the current state; 0 for a nip with no contact)."""
        along, across, weight = np.zeros(2), np.zeros(2), np.zeros(2)
        nip_law.nip_slip(self.count, self.rows_k, self.rows_a, self.rows_rot, self.rows_depth,
                         data.efc_vel, along, across, weight)  # fmt: skip
        return along, across

    def contact_points(self, fallback: FloatArray) -> FloatArray:
        """(2, 3) each nip's contact point, the penetration-weighted mean over its contacts;
        `fallback` (2, 3) for a nip with none."""
        n = int(self.count[0])
        points, weight = np.zeros((2, 3)), np.zeros(2)
        for k, w, pos in zip(self.rows_k[:n], self.rows_depth[:n], self.rows_pos[:n],
                             strict=True):  # fmt: skip
            points[k] += w * pos
            weight[k] += w
        held = weight > 0.0
        points[held] /= weight[held, None]
        points[~held] = fallback[~held]
        return points

    def contact_counts(self) -> NDArray[np.int_]:
        """(2,) how many contacts each wheel has with the sheet now (2 on a strip hinge)."""
        n = int(self.count[0])
        return np.bincount(self.rows_k[:n], minlength=2)

    def solver_lag_s(self, speed_m_s: float) -> float:
        """The realised law's own lag beyond sigma / V at this rolling speed (the longer of the
        two directions; `twin.plants.mujoco.nip_law.solver_lag_s`)."""
        h = self.model.opt.timestep
        return max(nip_law.solver_lag_s(s, speed_m_s, h)
                   for s in (self.sigma_along, self.sigma_across))  # fmt: skip
