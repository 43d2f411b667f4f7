"""The MuJoCo plant: the mechanism and the sheet (strips or shell, seen through
`twin.plants.mujoco.sheets`), where contact physics decides slip and buckle. It applies the paper's
inputs (wheel accelerations) through servos and feedforward torques, steps the physics and measures
the paper's coordinates and the nip contacts from the simulated sheet itself.

Actuation: the commanded accelerations u (J eta_dot = u, eq 14) are integrated over each control
period into servo targets: rolling rates th_k_dot_ref (velocity servos) and steering angles and
rates phi_k_ref, phi_k_dot_ref (PD servos), with u held over the period. The gains are the
scenario's `[actuation]` section; models/README.md gives their time constants.

Measurement (in SI, per control period), `Measurement`:
- x, y, phi: the sheet's reference point C
  (`twin.plants.mujoco.sheets.layout.reference_point_local`),
  rigid with the flat part left of nip 1 (the root strip; for the shell a rigid fit of that
  part): x = 0 when C is midway between the nips (docs/model.md, the coordinates).
- delta: the material length of sheet between the two nip contact points minus their
  straight-line distance; its rate from the material velocities at the contacts along the
  line joining them (material in at nip 1, out at nip 2); the buckle height is the highest
  point of the sheet between the nips.
- per nip (`twin.plants.mujoco.nips`, from the wheel-sheet contact rows only): normal force,
  traction along
  and across the heading, slip (the sheet's velocity minus the wheel's at MuJoCo's contact
  point) along and across the heading, slip ratio |v_slip| / (r |th_dot|), whether it slides
  (traction >= 99 % of mu N) and whether it has lost contact (normal force below 10 % of the
  nip load).

The nip creep law (`contact.creep`) is applied by `twin.plants.mujoco.nips.NipRows` after every
`mj_step1`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import msgspec
import mujoco
import numpy as np
from numpy.typing import NDArray

from twin.config import Scenario, check_period
from twin.core.errors import ConfigError, ModelError, SimulationError, writing
from twin.core.model import DELTA, PHI, PHI1, TH1, X, Y, constraint_residual
from twin.plants.mujoco.mjcf import WARNING_TEXTS, build_spec, compile_model
from twin.plants.mujoco.names import ModelIds
from twin.plants.mujoco.nip_law import rolling_equilibrium_sin
from twin.plants.mujoco.nips import LOST_CONTACT_FRACTION, SLIDING_FRACTION, NipForces, NipRows
from twin.plants.mujoco.servo import advance_targets
from twin.plants.mujoco.sheets import ShellSheet, StripSheet, sheet_model
from twin.plants.mujoco.side_by_side import SideBySide
from twin.records.trajectory import TWIN_SAMPLE_FLAGS, TWIN_SAMPLE_LAYOUT, TwinRecord

FloatArray = NDArray[np.float64]
#: The nips are loaded at rest before t = 0 until the sheet is static (the contacts settle in
#: ~10 time constants, gravity settles the initial arch into a ruck whose slowest mode, ~15 Hz,
#: is damped in ~0.1 s), checked every `SETTLE_BLOCK_S`: between two checks the nips' push
#: changes by less than `SETTLE_PUSH_TOL` of it (plus `SETTLE_PUSH_FLOOR_N`) and no part of the
#: sheet moves faster than `SETTLE_SPEED_M_S` (a ruck on a floor is neutral to where it sits,
#: so a large one keeps drifting along the platen at ~1 mm/s; the nips hold it by MuJoCo's
#: static friction, whose creep drains a 5 um buckle by 0.2 um/s: the settle is kept short).
#: A 5 um ruck settles in 0.1 s (the shortest settle: a shell takes 0.12 s), a 50 um one in
#: 0.25 s.
SETTLE_MIN_S = 0.1
SETTLE_MAX_S = 1.0
SETTLE_BLOCK_S = 0.01
SETTLE_PUSH_TOL = 5e-3  # a shell under MuJoCo's friction creeps by 0.3 % a block
SETTLE_PUSH_FLOOR_N = 1e-4  # a flat sheet's push (0.1 mN) drifts by a few uN a block
SETTLE_SPEED_M_S = 5e-3
#: A settled buckle further than this from `sheet.initial_buckle_m` is built again, corrected.
BUCKLE_START_TOL = 0.03
#: impratio while settling: the soft friction's creep ~1e-4 of impratio 1's, a few nm in all.
SETTLE_IMPRATIO = 1e4
SETTLE_FRICTION = 100.0


#: What each of MuJoCo's warnings means for a run of the twin, in words.
WARNING_MEANINGS = {
    "mjWARN_BADQACC": "the accelerations became non-finite",
    "mjWARN_BADQVEL": "the velocities became non-finite or huge",
    "mjWARN_BADQPOS": "the positions became non-finite or huge",
    "mjWARN_CONTACTFULL": "more contacts than the model has room for",
    "mjWARN_CNSTRFULL": "more constraint rows than the model has room for",
    "mjWARN_INERTIA": "a body's inertia is not physical",
    "mjWARN_BADCTRL": "a control became non-finite",
}
#: The likely causes of an unstable run, as the twin's error states them.
UNSTABLE_ADVICE = (
    "likely causes: a timestep too long for the sheet's stiffness or speed (lower "
    "simulation.timestep_s), a sheet too stiff or too finely cut for it (sheet.youngs_modulus_pa, "
    "sheet.n_strips), or a command too violent (the controller's gains)"
)


@dataclass(frozen=True)
class NipContact:
    """What one nip's contact does, for wheel k (index k - 1 in the arrays)."""

    normal_force_n: FloatArray  # (2,)
    slip_along_m_s: FloatArray  # (2,) along the heading j_k
    slip_across_m_s: FloatArray  # (2,) along i_k
    slip_ratio: FloatArray  # (2,)
    sliding: NDArray[np.bool_]  # (2,)
    lost_contact: NDArray[np.bool_]  # (2,) normal force below LOST_CONTACT_FRACTION of the load
    material_u_m: FloatArray  # (2,) material coordinate of the contact across the sheet
    friction_force_n: FloatArray  # (2,) magnitude of the tangential contact force
    traction_along_n: FloatArray  # (2,) traction on the sheet along the heading
    traction_across_n: FloatArray  # (2,) ... across it


@dataclass(frozen=True)
class PeriodMean:
    """Means over a control period's physics steps of what was read after each step: each
    step moves the state by h times the velocities read after it (semi-implicit
    integration), so the period's displacement is the period times their mean.

    `material_velocity_m_s` is the sheet's velocity at each nip's contact point as the wheel
    side sees it: the wheel's own material velocity there (its rolling at the contact's
    effective radius, its steering turning the contact's offset) plus the measured slip."""

    roll_rate_rad_s: FloatArray  # (2,)
    material_velocity_m_s: FloatArray  # (2, 2) world x, y per nip
    contact_xy_m: FloatArray  # (2, 2) world x, y of each nip's contact point


@dataclass(frozen=True)
class Measurement:
    time_s: float
    p: FloatArray  # (8,)
    pdot: FloatArray  # (8,)
    nips: NipContact
    buckle_height_m: float


class MujocoPlant:
    """One scenario's MuJoCo model and data, with the paper's inputs and measurements; the
    loop's `Plant` (`twin.engine.loop`), with the no-slip kinematics and the slip reconstruction
    beside it (`side`, `twin.plants.mujoco.side_by_side`)."""

    name = "mujoco"

    def __init__(self, scenario: Scenario,
                 extend: Callable[[mujoco.MjSpec], None] | None = None) -> None:  # fmt: skip
        """`extend` adds a rig's fixtures to the model's spec
        (`twin.plants.mujoco.mjcf.compile_model`).

        The sheet is built arched with the stated excess length and settles into its ruck
        with the nips holding it; the settle keeps the excess to a few per cent (the nips'
        static friction gives a little while the arch falls: +5 % at 1 um, -2 % at 1 mm with
        30 strips). Off by more than `BUCKLE_START_TOL`, the sheet is built once more with
        the arch's excess scaled by what the settle took, which starts it within 1 % (a
        rebuild costs a compile and a settle, 0.1-0.2 s)."""
        self.scenario = scenario
        self._build(scenario, extend)
        target = scenario.sheet.initial_buckle_m
        got = float(self.measure().p[DELTA])
        if target > 0.0 and got > 0.0 and abs(got - target) > BUCKLE_START_TOL * target:
            sheet = msgspec.structs.replace(scenario.sheet, initial_buckle_m=target * target / got)
            self._build(msgspec.structs.replace(scenario, sheet=sheet), extend)

    def _build(self, built: Scenario, extend: Callable[[mujoco.MjSpec], None] | None) -> None:
        """The model of `built` (the scenario, or it with the arch's excess corrected), reset
        to t = 0."""
        scenario = self.scenario
        self.model = compile_model(built, extend)
        self.data = mujoco.MjData(self.model)
        self.ids = ModelIds.resolve(self.model)
        self.sheet: StripSheet | ShellSheet = sheet_model(scenario.sheet.kind)(
            self.model, self.data, scenario
        )
        self.nips = NipRows(self.model, scenario, self.ids, self.sheet.touches)
        self._roll_dofs = [n.roll_dof for n in self.ids.nips]
        self._vel6 = np.zeros(6)
        self.n_substeps = check_period(
            scenario.simulation.control_period_s, scenario.simulation.timestep_s
        )
        gravity = -self.model.opt.gravity[2]
        self._assembly_weight = [
            float(
                self.model.body_subtreemass[
                    self.model.jnt_bodyid[self.model.dof_jntid[n.carriage_dof]]
                ]
            )
            * gravity
            for n in self.ids.nips
        ]
        # Effective inertia of each rolling and steering joint (mass-matrix diagonal at the
        # reference pose): the feedforward torque for an acceleration u is I u.
        mass = np.zeros((self.model.nv, self.model.nv))
        scratch = mujoco.MjData(self.model)
        mujoco.mj_forward(self.model, scratch)
        mujoco.mj_fullM(self.model, scratch, mass)
        #: The drives' inertias at the reference pose (roll 1, roll 2, steer 1, steer 2).
        self.inertia = np.array(
            [mass[n.roll_dof, n.roll_dof] for n in self.ids.nips]
            + [mass[n.steer_dof, n.steer_dof] for n in self.ids.nips]
        )
        #: The state the plant carries between periods, which a backend that steps it (the
        #: compiled one, `twin.plants.mujoco.compiled`) advances in place: the feedforward
        #: torques I u of the command held, and the servo targets (th1d_ref, th2d_ref,
        #: phi1_ref, phi2_ref, phi1d_ref, phi2d_ref).
        self.feedforward = np.zeros(4)
        self._forces = NipForces(np.zeros(2), np.zeros(2), np.zeros(2))
        self.targets = np.zeros(6)
        self.reset()

    # ---------------------------------------------------------------------------- state
    def reset(self) -> None:
        """t = 0: sheet placed by the scenario, moving at V along y with the wheels rolling at
        V/r, unsteered, and the nips loaded, in static equilibrium.

        The nips are loaded first, at rest, until the sheet is static: the wheels come down onto the
        sheet, the sheet onto the idlers and platen, and gravity settles the initial arch
        (`sheet.initial_buckle_m`) into the ruck it makes on the platen, the nips holding it by
        MuJoCo's own (static) friction. Then the velocities are set, the clock restarts at 0,
        and the creep law takes over the nips, their contact patches loaded with the traction
        that holds the settled sheet (`twin.plants.mujoco.nip_law`). A sheet that pushes a nip
        beyond its cone is refused (`ConfigError`): such a run would start sliding.
        """
        m, d, ids = self.model, self.data, self.ids
        mujoco.mj_resetData(m, d)
        mujoco.mj_forward(m, d)  # kinematics and flex vertex positions
        for k, nip in enumerate(ids.nips):
            # The actuator carries the nip load less the assembly's weight, so that the wheel
            # presses on the sheet with nip_force_n.
            load = self.scenario.contact.nip_force_n - self._assembly_weight[k]
            d.ctrl[nip.nip_force] = -load
            # Lower the wheel onto the sheet's top surface.
            b = self.scenario.mechanism.nip_half_span_m
            top = self.sheet.top_at(np.array([(-b, b)[k], 0.0, 0.0]))
            d.qpos[nip.carriage_qpos] = top - self.scenario.sheet.thickness_m
        self.targets[:] = 0.0
        self.feedforward[:] = 0.0
        self._write_targets()
        # At rest a nip below its cone does not creep (creep is a rolling phenomenon), but
        # MuJoCo's soft friction would (~0.4 mm/s at 1.4 N and impratio 1): held stiff here.
        # The falling arch's transient would also slide the nips: they are held by a cone
        # SETTLE_FRICTION wide until the sheet is at rest (its static push is well inside mu N).
        impratio = m.opt.impratio
        wheels = [nip.wheel_geom for nip in ids.nips]
        friction = m.geom_friction[wheels, 0].copy()
        m.opt.impratio = SETTLE_IMPRATIO
        m.geom_friction[wheels, 0] = SETTLE_FRICTION
        held = self._settle()
        m.opt.impratio = impratio
        m.geom_friction[wheels, 0] = friction
        self.check_health()
        self._check_start(held)
        speed = self.scenario.initial.speed_m_s
        w0 = speed / self.scenario.mechanism.wheel_radius_m
        d.qvel[:] = 0.0
        self.sheet.set_velocity(0.0, speed)
        for nip in ids.nips:
            d.qvel[nip.roll_dof] = w0
        toe = self._equilibrium_toe_in(held)
        for k, nip in enumerate(ids.nips):
            d.qpos[nip.steer_qpos] = toe[k]
        self.targets[:] = [w0, w0, toe[0], toe[1], 0.0, 0.0]
        self._write_targets()
        d.time = 0.0
        # The patches start loaded with the traction that holds the settled sheet.
        held = self._turned(held, toe)
        self.nips.start(held)
        mujoco.mj_forward(m, d)
        self.nips.update(d)
        self._forces = held
        points, velocity = self._contact_velocities()
        self.period_mean = PeriodMean(d.qvel[self._roll_dofs].copy(), velocity, points[:, :2])
        sim = self.scenario.simulation
        self.side = SideBySide(
            self.scenario.model(sim.controller_convention), self.measure(), sim.control_period_s
        )
        #: At t = 0, not stepped since (`start` resets a plant that has been stepped).
        self.fresh = True

    def _equilibrium_toe_in(self, held: NipForces) -> FloatArray:
        """(2,) steering angles at t = 0: unsteered (the paper's start), or with `[contact]
        start = "rolling-equilibrium"` toed in so that each wheel's lateral rolling speed
        V sin(phi_k) carries the sheet inwards exactly as fast as the ruck's push makes it
        creep outwards (`twin.plants.mujoco.nip_law.rolling_equilibrium_sin`: asin(F_k / K_across)
        when the
        K agree). MuJoCo's own friction (no stated K) starts unsteered."""
        if self.scenario.contact.start != "rolling-equilibrium" or not self.nips.physical:
            return np.zeros(2)
        nips = self.nips
        # Settled unsteered, the across rows are world x: nip 1 is pushed to -x, its traction +x.
        sines = np.array([rolling_equilibrium_sin(float(f), nips.k_along, nips.k_across)
                          for f in held.across_n])  # fmt: skip
        if not np.isfinite(sines).all():
            raise ConfigError(
                f"contact.start = 'rolling-equilibrium': the initial buckle pushes the nips "
                f"with {np.abs(held.across_n).max():.3g} N, more than creep coefficients of "
                f"{nips.k_along:.4g} / {nips.k_across:.4g} N can balance by steering"
            )
        return np.arcsin(sines)

    @staticmethod
    def _turned(held: NipForces, steer: FloatArray) -> NipForces:
        """The settled tractions (taken unsteered: along = world y, across = world x) in the
        frames of wheels steered by `steer`."""
        s, c = np.sin(steer), np.cos(steer)
        fx, fy = held.across_n, held.along_n
        return NipForces(held.normal_n.copy(), fx * s + fy * c, fx * c - fy * s)

    def _settle(self) -> NipForces:
        """Step at rest until the sheet is static (`SETTLE_*`); the forces the nips then carry
        (read with the settle's stiff friction: a soft row's first solve would report only part
        of them). A sheet that does not come to rest is a `ModelError` naming what moved."""
        m, d = self.model, self.data
        block = round(SETTLE_BLOCK_S / m.opt.timestep)
        last = None
        while True:
            for _ in range(block):
                mujoco.mj_step(m, d)
            mujoco.mj_forward(m, d)
            self.nips.update(d, rotate=False)
            held = self.nips.forces(d)
            push = held.tangential_n
            speed = float(np.abs(d.cvel[self.sheet.bodies, 3:]).max())
            if (
                last is not None
                and d.time >= SETTLE_MIN_S - 1e-12
                and np.all(np.abs(push - last) <= SETTLE_PUSH_TOL * push + SETTLE_PUSH_FLOOR_N)
                and speed < SETTLE_SPEED_M_S
            ):
                return held
            if d.time >= SETTLE_MAX_S - 1e-12:
                raise ModelError(
                    f"the sheet did not come to rest in {SETTLE_MAX_S:g} s of settling (it still "
                    f"moves at {speed:.3g} m/s, the nips' push changed from "
                    f"{last} to {push} N in {SETTLE_BLOCK_S:g} s): a sheet this fine for the "
                    f"timestep, or a buckle the nips cannot hold"
                )
            last = push

    def _check_start(self, held: NipForces) -> None:
        """Refuse a start the nips cannot hold: the settled sheet's push beyond the cone mu N
        of a nip (the run would begin sliding, its buckle draining before any control)."""
        sc = self.scenario
        cone = sc.contact.wheel_friction * held.normal_n
        push = held.tangential_n
        worst = int(np.argmax(push / np.maximum(cone, 1e-300)))
        if push[worst] > cone[worst]:
            raise ConfigError(
                f"the settled sheet pushes nip {worst + 1} with {push[worst]:.3g} N, beyond its "
                f"cone mu N = {cone[worst]:.3g} N (sheet.initial_buckle_m = "
                f"{sc.sheet.initial_buckle_m:g} m, sheet.n_strips = {sc.sheet.n_strips}): the run "
                f"would start sliding; raise contact.nip_force_n or the buckle (a small ruck "
                f"pushes hardest, models/README.md)"
            )

    def creep_report(self) -> dict[str, Any]:
        """The nips' creep law as the run applied it (for the summary): K and sigma per
        direction, the patch's tangential stiffness k_t = K / sigma, and the realised law's own
        lag beyond sigma / V at the initial speed."""
        nips = self.nips
        physical = nips.physical
        speed = self.scenario.initial.speed_m_s
        return {
            "mode": self.scenario.contact.creep.value,
            "coefficient_along_n": nips.k_along if physical else None,
            "coefficient_across_n": nips.k_across if physical else None,
            "relaxation_length_along_m": nips.sigma_along if physical else None,
            "relaxation_length_across_m": nips.sigma_across if physical else None,
            "tangential_stiffness_along_n_m": nips.k_along / nips.sigma_along if physical else None,
            "tangential_stiffness_across_n_m": (
                nips.k_across / nips.sigma_across if physical else None
            ),
            "response_time_s": (
                max(nips.sigma_along, nips.sigma_across) / speed if physical else None
            ),
            "solver_lag_s": nips.solver_lag_s(speed) if physical else None,
            "impratio": float(self.model.opt.impratio),
        }

    def _write_targets(self) -> None:
        d, tg, ff = self.data, self.targets, self.feedforward
        for k, nip in enumerate(self.ids.nips):
            d.ctrl[nip.drive] = tg[k]
            d.ctrl[nip.steer] = tg[2 + k]
            d.ctrl[nip.steer_rate] = tg[4 + k]
            d.ctrl[nip.drive_torque] = ff[k]
            d.ctrl[nip.steer_torque] = ff[2 + k]

    def hold(self, roll_rate_rad_s: FloatArray, steer_rad: FloatArray) -> None:
        """Set the servo targets (rolling rates, steering angles at rest) directly, for rigs
        that hold the wheels still relative to the sheet (the traction rig,
        `twin.experiments.traction`);
        a following `step` with u = 0 holds them. A manoeuvre is a controller
        (`controllers.manoeuvre`), not this."""
        self.targets[:2] = roll_rate_rad_s
        self.targets[2:4] = steer_rad
        self.targets[4:] = 0.0
        self.feedforward[:] = 0.0
        self._write_targets()

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    def step(self, u: FloatArray, period_s: float) -> Measurement:
        """Hold u (wheel accelerations) for one control period: integrate the servo targets
        and step the physics `n_substeps` times; raise `SimulationError` on MuJoCo warnings
        or a non-finite state, naming them and the time.

        Each physics step is split (mj_step2, then mj_step1) so that when the period ends the
        positions, velocities and contacts derived from the state are those of the new state
        (mj_step leaves those of the step's start); the nip contact forces are read right
        after the last mj_step2, as the forces that acted over the last step.
        """
        m, d, tg = self.model, self.data, self.targets
        h = m.opt.timestep
        self.feedforward[:] = self.inertia * u
        roll, velocity, where = np.zeros(2), np.zeros((2, 2)), np.zeros((2, 2))
        for _ in range(self.n_substeps):
            advance_targets(tg, u, h)
            self._write_targets()
            self._apply_drag()
            mujoco.mj_step2(m, d)
            # An unstable step resets MuJoCo's data (and its constraint rows): the warning is
            # reported before the rows are read.
            if d.warning.number.any():
                self.check_health()
            self._forces = self.nips.after_solve(d)
            mujoco.mj_step1(m, d)
            self.nips.update(d)
            roll += d.qvel[self._roll_dofs]
            points, v = self._contact_velocities()
            velocity += v
            where += points[:, :2]
        n = self.n_substeps
        self.period_mean = PeriodMean(roll / n, velocity / n, where / n)
        self.check_health()
        self.fresh = False
        meas = self.measure()
        self.side.advance(meas, self.period_mean)
        return meas

    # ------------------------------------------------------------------ the loop's Plant
    def backend(self, fast: bool = True) -> Any:
        """How the loop runs this plant (`twin.engine.loop.Backend`): compiled
        (`twin.plants.mujoco.compiled.CompiledTwin`, the strip sheet's) when `fast`, else this
        plant's own Python (`twin.plants.backend.ReferenceBackend`), which the compiled one is
        tested equal to."""
        if fast and isinstance(self.sheet, StripSheet) and self.nips.rotate:
            from twin.plants.mujoco.compiled import CompiledTwin  # loads numba

            return CompiledTwin(self)
        from twin.plants.backend import ReferenceBackend

        return ReferenceBackend(self, TWIN_SAMPLE_LAYOUT, TWIN_SAMPLE_FLAGS,
                                self.scenario.simulation.control_period_s)  # fmt: skip

    @property
    def initial_buckle_m(self) -> float:
        """The buckle a run starts with by design: the sheet is built with it."""
        return self.scenario.sheet.initial_buckle_m

    def sheet_geometry(self, p: FloatArray) -> Any:
        """The sheet as `[sensing]`'s sensors see it now (`twin.plants.sensing.SheetGeometry`):
        the strips themselves."""
        if not isinstance(self.sheet, StripSheet):
            raise ConfigError("[sensing] sensors read the strip sheet (sheet.kind = 'strips'); "
                              "the shell's edges are not resolved")  # fmt: skip
        return self.sheet

    def start(self) -> Measurement:
        """The measurement at t = 0 (reset, settling again, only if the plant has moved)."""
        if not self.fresh:
            self.reset()
        return self.measure()

    def sample(self, measurement: Measurement, scene: bool) -> dict[str, Any]:
        """The twin's own fields of a sample: the nips, the buckle, the constraint residual
        A(p) pdot and the side-by-side; the sheet's 3-D section only for a scene."""
        nips, side = measurement.nips, self.side
        model = side.model
        p, pdot = measurement.p.tolist(), measurement.pdot.tolist()
        residual = constraint_residual(
            model.nip_half_span_m, model.wheel_radius_m, model.sigma, p, pdot
        )
        return {
            "normal_force_n": nips.normal_force_n,
            "slip_along_m_s": nips.slip_along_m_s,
            "slip_across_m_s": nips.slip_across_m_s,
            "slip_ratio": nips.slip_ratio,
            "sliding": nips.sliding,
            "friction_force_n": nips.friction_force_n,
            "traction_along_n": nips.traction_along_n,
            "traction_across_n": nips.traction_across_n,
            "lost_contact": nips.lost_contact,
            "buckle_height_m": measurement.buckle_height_m,
            "constraint_residual": np.array(residual),
            "analytic_p": side.analytic.copy(),
            "reconstruction_p": side.reconstruction.copy(),
            **({"section": self.sheet.section()} if scene else {}),
        }

    def finish(self, rows: dict[str, list[Any]], wall_s: float) -> TwinRecord:
        """The run's `TwinRecord` from the rows' twin fields."""
        names = [f.name for f in fields(TwinRecord) if f.name not in ("real_time_factor", "creep")]
        arrays = {k: np.array(rows.get(k, [])) for k in names}
        arrays["sliding"] = arrays["sliding"].astype(bool)
        arrays["lost_contact"] = arrays["lost_contact"].astype(bool)
        samples = len(rows.get("normal_force_n", []))
        simulated = max(samples - 1, 0) * self.scenario.simulation.control_period_s
        return TwinRecord(
            **arrays,
            real_time_factor=simulated / wall_s if wall_s > 0 else math.inf,
            creep=self.creep_report(),
        )

    def _contact_velocities(self) -> tuple[FloatArray, FloatArray]:
        """Each nip's contact point (2, 3) and the sheet's velocity there as the wheel side
        sees it (2, 2): the wheel's material velocity at the point plus the slip. A wheel that
        has lifted off the sheet says nothing about it: there the sheet's own material
        velocity under the wheel is used (the summary counts how often: lost_contact)."""
        d = self.data
        r = self.scenario.mechanism.wheel_radius_m
        lowest = np.array([d.xpos[n.wheel_body] - (0.0, 0.0, r) for n in self.ids.nips])
        points = self.nips.contact_points(lowest)
        along, across = self.nips.slip(d)
        out = np.zeros((2, 2))
        touching = self.nips.contact_counts() > 0
        for k, nip in enumerate(self.ids.nips):
            if not touching[k]:
                out[k] = self.sheet.material_at(lowest[k])[1][:2]
                continue
            mujoco.mj_objectVelocity(
                self.model, d, mujoco.mjtObj.mjOBJ_BODY, nip.wheel_body, self._vel6, 0
            )
            w, lever = self._vel6[:3], points[k] - d.xpos[nip.wheel_body]
            wheel = self._vel6[3:5] + np.array(
                [w[1] * lever[2] - w[2] * lever[1], w[2] * lever[0] - w[0] * lever[2]]
            )  # in-plane part of v + w x lever
            psi = d.qpos[nip.steer_qpos]
            s, c = math.sin(psi), math.cos(psi)
            out[k] = wheel + along[k] * np.array([s, c]) + across[k] * np.array([c, -s])
        return points, out

    def _apply_drag(self) -> None:
        drag = self.scenario.contact.platen_drag_n
        if drag > 0.0:
            self.sheet.apply_drag(drag)

    def check_health(self) -> None:
        """Raise the `SimulationError` that names what MuJoCo warned of, or the non-finite
        state, if either happened since the last step."""
        d = self.data
        counts = d.warning.number  # (mjNWARNING,) one numpy read, not a Python loop
        if counts.any():
            named = [i for i, n in enumerate(counts) if n]
            bad = [f"{mujoco.mjtWarning(i).name} x{counts[i]}" for i in named]
            said = f"; MuJoCo said: {WARNING_TEXTS[-1]}" if WARNING_TEXTS else ""
            what = "; ".join(WARNING_MEANINGS.get(mujoco.mjtWarning(i).name, "") for i in named)
            raise SimulationError(
                f"the simulation went unstable: {what.strip('; ') or 'MuJoCo warned'} "
                f"({', '.join(bad)}{said}); {UNSTABLE_ADVICE}",
                time_s=self.time_s,
            )
        for name, values in (("position", d.qpos), ("velocity", d.qvel)):
            bad_dofs = np.flatnonzero(~np.isfinite(values))
            if bad_dofs.size:
                joint = self._joint_of(int(bad_dofs[0]), name == "position")
                raise SimulationError(
                    f"the simulation went unstable: the {name} of joint {joint!r} became "
                    f"non-finite; {UNSTABLE_ADVICE}",
                    time_s=self.time_s,
                )

    def _joint_of(self, index: int, in_qpos: bool) -> str:
        """The name of the joint whose qpos (or dof) `index` is."""
        m = self.model
        starts = m.jnt_qposadr if in_qpos else m.jnt_dofadr
        joint = int(np.searchsorted(starts, index, side="right")) - 1
        return mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, joint) or f"joint {joint}"

    # ---------------------------------------------------------------------- measurement
    def measure(self) -> Measurement:
        """The paper's coordinates and the nip contacts, measured on the simulated sheet.

        The sheet material under each nip (for delta and its rate) is found by
        `twin.plants.mujoco.sheets`
        under the wheel's lowest point; slip and forces are those of the wheel-sheet contact
        rows (`twin.plants.mujoco.nips`): slip at the contact point now, forces of the last physics
        step, so a wheel that has lifted off reads 0 N.
        """
        d, ids = self.data, self.ids
        sc = self.scenario
        r = sc.mechanism.wheel_radius_m
        mu = sc.contact.wheel_friction
        c_world, phi, v_c, omega_z = self.sheet.pose()
        forces = self._forces
        normal, friction = forces.normal_n.copy(), forces.tangential_n
        along, across = self.nips.slip(d)
        ratio = np.zeros(2)
        material = np.zeros((2, 2))  # (u, v) of each nip point on the sheet
        points, v_mat = np.zeros((2, 3)), np.zeros((2, 3))
        for k, nip in enumerate(ids.nips):
            points[k] = d.xpos[nip.wheel_body] - np.array([0.0, 0.0, r])
            material[k], v_mat[k] = self.sheet.material_at(points[k])
            slip = math.sqrt(along[k] * along[k] + across[k] * across[k])
            ratio[k] = slip / max(r * abs(d.qvel[nip.roll_dof]), 1e-12)
        if self.nips.physical:
            sliding = self.nips.sliding.copy()
        else:
            sliding = (normal > 0.0) & (friction >= SLIDING_FRACTION * mu * normal)
        lost = normal < LOST_CONTACT_FRACTION * sc.contact.nip_force_n
        # Sums written out, left to right (not BLAS's order): the compiled backend
        # (`twin.plants.mujoco.compiled`) computes the same to the bit.
        c0, c1, c2 = (points[1] - points[0]).tolist()
        distance = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
        # The sheet's material coordinates are those of its flat reference: the material
        # distance between the nip points is the plane distance of their material coordinates.
        du, dv = (material[1] - material[0]).tolist()
        delta = math.sqrt(du * du + dv * dv) - distance
        # Material enters the span at nip 1 and leaves at nip 2 along the chord.
        w0, w1, w2 = (v_mat[0] - v_mat[1]).tolist()
        delta_dot = (w0 * c0 + w1 * c1 + w2 * c2) / distance

        p = np.zeros(8)
        pdot = np.zeros(8)
        p[X], p[Y], p[PHI], p[DELTA] = c_world[0], c_world[1], phi, delta
        pdot[X], pdot[Y], pdot[PHI], pdot[DELTA] = v_c[0], v_c[1], omega_z, delta_dot
        for k, nip in enumerate(ids.nips):
            p[TH1 + k] = d.qpos[nip.roll_qpos]
            pdot[TH1 + k] = d.qvel[nip.roll_dof]
            p[PHI1 + k] = d.qpos[nip.steer_qpos]
            pdot[PHI1 + k] = d.qvel[nip.steer_dof]
        return Measurement(
            time_s=self.time_s,
            p=p,
            pdot=pdot,
            nips=NipContact(
                normal_force_n=normal,
                slip_along_m_s=along,
                slip_across_m_s=across,
                slip_ratio=ratio,
                sliding=sliding,
                lost_contact=lost,
                material_u_m=material[:, 0],
                friction_force_n=friction,
                traction_along_n=forces.along_n.copy(),
                traction_across_n=forces.across_n.copy(),
            ),
            buckle_height_m=self.sheet.buckle_height(),
        )


def export_xml(scenario: Scenario, path: Path) -> Path:
    """Write the composed model as one self-contained MJCF file (loads in MuJoCo alone), with
    the keyframe "home": the state the twin starts its runs from (nips loaded, the sheet
    settled in its ruck, the wheels rolling at V / r, the servo targets in ctrl), so that the
    exported model, reset to it, feeds the sheet in a viewer. Outside the twin its nips run
    on MuJoCo's own friction: the creep law is applied by `twin.plants.mujoco.nips` every step. The
    paper
    scenario's is committed as models/paper.xml (tested to be what a fresh export writes)."""
    plant = MujocoPlant(scenario)  # reset to t = 0 on construction
    spec = build_spec(scenario)
    d = plant.data
    spec.add_key(name="home", time=0.0, qpos=d.qpos.tolist(), qvel=d.qvel.tolist(),
                 ctrl=d.ctrl.tolist())  # fmt: skip
    spec.compile()
    xml = spec.to_xml()
    head, sep, body = xml.partition("\n")
    note = (f"<!-- The composed model of scenario {scenario.name!r} with its home keyframe, "
            f"written by `twin model export {scenario.name} FILE`. -->")  # fmt: skip
    text = f"{head}{sep}{note}\n{body}" if head.startswith("<mujoco") else f"{note}\n{xml}"
    with writing(path):
        path.write_text(text, encoding="utf-8")
    return path
