"""The loop that owns time: controller and plant composed, a run from a scenario to a record.

`run_analytic` is the paper's simulation: the closed loop (eq 17 + the controller's law + its
DSC filter, 18 states) integrated in continuous time by compiled fixed-step RK4
(`twin.closed_loop`; `twin.integrate` says why that method and step).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator, Sequence
from dataclasses import fields
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from controllers.paper import Command, Observation, PaperController
from twin.closed_loop import ClosedLoop
from twin.config import Scenario
from twin.errors import ConfigError, SimulationError
from twin.integrate import check_step, rk4_step
from twin.model import BuckleConvention, NipModel, sheet_rates
from twin.plant_analytic import N_STATE, AnalyticPlant
from twin.trajectory import RunResult, Trajectory, TwinRecord

FloatArray = NDArray[np.float64]

#: Closed-loop state layout: [p (0:8), pdot (8:16), z (16:18)].
Z_SLICE = slice(N_STATE, N_STATE + 2)


def build_controller(
    scenario: Scenario, convention: BuckleConvention | None = None
) -> PaperController:
    """The scenario's controller on the analytic model of the given (or `[analytic]`) convention."""
    if scenario.controller_kind != "paper":  # validated in config; guard new kinds here
        raise ConfigError(f"controller.kind {scenario.controller_kind!r} is not implemented")
    return PaperController(scenario.model(convention), scenario.gains, scenario.reference)


def closed_loop_initial_state(
    scenario: Scenario, plant: AnalyticPlant, controller: PaperController
) -> FloatArray:
    x0 = plant.initial_state(scenario.initial)
    z0 = controller.initial_filter_state(0.0, x0[:8], x0[8:])  # ERRATA item 16
    return np.concatenate([x0, z0])


def trajectory_from_states(
    controller: PaperController, time_s: FloatArray, states: FloatArray
) -> Trajectory:
    """Evaluate the controller on a whole sampled closed-loop run at once (batched kernels)."""
    p, pdot, z = states[:, :8], states[:, 8:16], states[:, Z_SLICE]
    cmd = controller.evaluate(time_s, p, pdot, z)
    return Trajectory(
        time_s=time_s,
        p=p.copy(),
        pdot=pdot.copy(),
        u=cmd.u,
        v=cmd.v,
        steer_rate_unfiltered=cmd.steer_rate_unfiltered,
        steer_rate_filtered=cmd.steer_rate_filtered,
        surface=cmd.surface,
        reference=cmd.reference,
        reference_rate=np.broadcast_to(controller.reference.rates(), cmd.reference.shape).copy(),
    )


def n_steps_for(duration_s: float, step_s: float) -> int:
    """The whole number of steps that spans duration_s; the step must divide it."""
    n = round(duration_s / step_s)
    if n < 1 or abs(n * step_s - duration_s) > 1e-9 * duration_s:
        raise ConfigError(
            f"duration_s = {duration_s!r} is not an integer multiple of the step {step_s!r} s"
        )
    return n


def run_analytic(scenario: Scenario, step_s: float | None = None) -> RunResult:
    """The paper's closed loop on the analytic plant, from t = 0 to scenario.duration_s.

    A `SimulationError` half-way (a singular N, a non-finite state) does not raise: the result
    carries it, with the trajectory up to the last good step, so that every sink can still
    write what happened.
    """
    step_s = scenario.analytic.step_s if step_s is None else step_s
    n_steps = n_steps_for(scenario.duration_s, step_s)
    controller = build_controller(scenario)
    plant = AnalyticPlant(scenario.model())
    x0 = closed_loop_initial_state(scenario, plant, controller)
    check_step(step_s, min(scenario.gains.tau_s))
    loop = ClosedLoop(controller)
    error: SimulationError | None = None
    start = time.perf_counter()
    try:
        states = loop.integrate_rk4(x0, n_steps, step_s)
    except SimulationError as exc:
        states, error = exc.partial_states, exc  # type: ignore[attr-defined]
    wall = time.perf_counter() - start
    time_s = np.arange(states.shape[0], dtype=float) * step_s
    return RunResult(
        scenario=scenario,
        plant="analytic",
        trajectory=trajectory_from_states(controller, time_s, states),
        wall_time_s=wall,
        error=error,
    )


class RowSink(Protocol):
    """A consumer of a run's samples as they happen (e.g. `twin.record.McapRecorder`)."""

    def write(self, row: dict[str, Any]) -> None: ...


def run_mujoco(scenario: Scenario, sinks: Sequence[RowSink] = ()) -> RunResult:
    """The paper's controller in the MuJoCo step loop, at `simulation.control_period_s`.

    Each control period: measure the sheet and the nips, run the controller (its DSC filter
    advanced exactly over the period), hold its u while the physics steps. The controller's
    model has `simulation.controller_convention` (the validated, material sign by default).
    Beside it, the analytic kinematics (eqs 9-12, same convention) driven by the measured
    wheel states from the same initial state. A `SimulationError` half-way is carried in the
    result with everything recorded up to it.
    """
    # Imported here: the analytic path must not pay for loading MuJoCo.
    from twin.plant_mujoco import MujocoPlant

    period = scenario.simulation.control_period_s
    n_steps = n_steps_for(scenario.duration_s, period)
    convention = scenario.simulation.controller_convention
    controller = build_controller(scenario, convention)
    model = scenario.model(convention)
    plant = MujocoPlant(scenario)
    rows: dict[str, list[Any]] = {k: [] for k in _TWIN_FIELDS}
    reference_rate = np.array(controller.reference.rates())
    error: SimulationError | None = None
    start = time.perf_counter()
    meas = plant.measure()
    z = controller.initial_filter_state(0.0, meas.p, meas.pdot)
    side = SideBySide(model, meas, period)
    try:
        for i in range(n_steps + 1):
            cmd, z_next = controller.step(Observation(meas.time_s, meas.p, meas.pdot), z, period)
            # The sheet's 3-D section is only for the sinks' scenes: not computed without them.
            section = plant.sheet.section() if sinks else None
            row = twin_row(meas, cmd, side, model, reference_rate, section)
            for key in _TWIN_FIELDS:
                rows[key].append(row[key])
            for sink in sinks:
                sink.write(row)
            if i == n_steps:
                break
            plant.step(cmd.u, period)
            meas = plant.measure()
            side.advance(meas, plant.period_mean)
            z = z_next
    except SimulationError as exc:
        error = exc
    wall = time.perf_counter() - start
    arrays = {k: np.array(v) for k, v in rows.items()}
    trajectory = Trajectory(**{f.name: arrays[f.name] for f in fields(Trajectory)})
    simulated = float(arrays["time_s"][-1]) if len(trajectory) else 0.0
    arrays["sliding"] = arrays["sliding"].astype(bool)
    arrays["lost_contact"] = arrays["lost_contact"].astype(bool)
    twin = TwinRecord(
        **{f.name: arrays[f.name] for f in fields(TwinRecord) if f.name not in _RUN_FIELDS},
        real_time_factor=simulated / wall if wall > 0 else math.inf,
        creep=plant.creep_report(),
    )
    return RunResult(scenario, "mujoco", trajectory, wall, error, twin)


#: What a `TwinRecord` holds of the run as a whole, not per sample.
_RUN_FIELDS = ("real_time_factor", "creep")
#: What a twin run keeps of each row: the fields of its `Trajectory` and `TwinRecord`.
_TWIN_FIELDS = tuple(
    f.name for cls in (Trajectory, TwinRecord) for f in fields(cls) if f.name not in _RUN_FIELDS
)


class SideBySide:
    """The twin's accountable side-by-side: from the twin's state at t = 0, the paper's no-slip
    kinematics (`analytic`) and the same kinematics plus the measured contact slip
    (`reconstruction`), both driven by the measured wheels held first-order between samples.
    What the twin departs from `analytic` is the no-slip assumption's error; what it departs
    from `reconstruction` is what the measured slip does not account for."""

    def __init__(self, model: NipModel, meas: Any, period_s: float) -> None:
        self.model, self.period_s = model, period_s
        self.analytic = meas.p[:4].copy()
        self.reconstruction = meas.p[:4].copy()
        self._steer = meas.p[6:8].copy()

    def advance(self, meas: Any, rates: Any) -> None:
        """Integrate both over the sample interval that ends at `meas`, with the interval's
        mean rates (`MujocoPlant.period_mean`)."""
        m, dt, steer = self.model, self.period_s, meas.p[6:8]
        self.analytic = kinematics_step(m, self.analytic, self._steer, steer, rates, dt, False)
        self.reconstruction = kinematics_step(
            m, self.reconstruction, self._steer, steer, rates, dt, True
        )
        self._steer = steer.copy()


def twin_row(meas: Any, cmd: Command, side: SideBySide, model: NipModel,
             reference_rate: FloatArray, section: FloatArray | None) -> dict[str, Any]:  # fmt: skip
    """One sample of a twin run: what the record keeps and what the sinks receive."""
    nips = meas.nips
    return {
        "time_s": meas.time_s,
        "p": meas.p,
        "pdot": meas.pdot,
        "u": cmd.u,
        "v": cmd.v,
        "steer_rate_unfiltered": cmd.steer_rate_unfiltered,
        "steer_rate_filtered": cmd.steer_rate_filtered,
        "surface": cmd.surface,
        "reference": cmd.reference,
        "reference_rate": reference_rate,
        "normal_force_n": nips.normal_force_n,
        "slip_along_m_s": nips.slip_along_m_s,
        "slip_across_m_s": nips.slip_across_m_s,
        "slip_ratio": nips.slip_ratio,
        "sliding": nips.sliding,
        "friction_force_n": nips.friction_force_n,
        "traction_along_n": nips.traction_along_n,
        "traction_across_n": nips.traction_across_n,
        "lost_contact": nips.lost_contact,
        "buckle_height_m": meas.buckle_height_m,
        "constraint_residual": model.constraints(meas.p) @ meas.pdot,
        "analytic_p": side.analytic.copy(),
        "reconstruction_p": side.reconstruction.copy(),
        "section": section,
    }


def analytic_rows(result: RunResult) -> Iterator[dict[str, Any]]:
    """The samples of an analytic run as sink rows; the sheet's section is drawn flat."""
    tr, sheet = result.trajectory, result.scenario.sheet
    for i in range(len(tr)):
        yield {
            "time_s": float(tr.time_s[i]), "p": tr.p[i], "pdot": tr.pdot[i], "u": tr.u[i],
            "v": tr.v[i], "steer_rate_unfiltered": tr.steer_rate_unfiltered[i],
            "steer_rate_filtered": tr.steer_rate_filtered[i], "surface": tr.surface[i],
            "reference": tr.reference[i], "reference_rate": tr.reference_rate[i],
            "section": flat_section(tr.p[i], sheet.width_m),
        }  # fmt: skip


def flat_section(p: FloatArray, width_m: float) -> FloatArray:
    """(2, 3) where a flat, rigid sheet at pose p crosses the nip line (world y = 0)."""
    x, y, phi = float(p[0]), float(p[1]), float(p[2])
    c, s = math.cos(phi), math.sin(phi)
    # Points C + a (c, s) + t (-s, c) with y = 0 at a = -W/2 and a = +W/2.
    out = np.zeros((2, 3))
    for k, a in enumerate((-width_m / 2.0, width_m / 2.0)):
        t = -(y + a * s) / c
        out[k, :2] = x + a * c - t * s, 0.0
    return out


def kinematics_step(model: NipModel, q: FloatArray, steer_start: FloatArray,
                    steer_end: FloatArray, rates: Any, dt: float,
                    with_slip: bool) -> FloatArray:  # fmt: skip
    """One RK4 step of the sheet's (x, y, phi, delta) over a sample interval.

    Without slip, the paper's no-slip kinematics (eqs 9-12): the nips at (-b, 0) and (b, 0)
    carry the sheet at r th_k dot along their headings, with the steering angles first-order
    held between the samples and the rolling rates at their means over the interval's physics
    steps. With slip, the twin's reconstruction: the nips at their measured contact points
    carry it at the wheel-side velocity there plus the measured slip, at their interval means
    (`twin.plant_mujoco.PeriodMean`)."""
    b, r, sg = model.nip_half_span_m, model.wheel_radius_m, model.sigma
    if with_slip:
        (x1, y1), (x2, _) = rates.contact_xy_m
        v = rates.material_velocity_m_s.ravel()

        def moving(t: float, p: FloatArray) -> FloatArray:
            x, y, d = float(p[0]), float(p[1]), float(p[3])
            return np.array(sheet_rates(sg, x, y, d, x1, y1, x2, v[0], v[1], v[2], v[3]))

        return rk4_step(moving, 0.0, q, dt)

    speed = [r * float(w) for w in rates.roll_rate_rad_s]

    def rolling(t: float, p: FloatArray) -> FloatArray:
        f = t / dt
        v = np.empty(4)
        for k in range(2):
            a = (1.0 - f) * steer_start[k] + f * steer_end[k]
            v[2 * k], v[2 * k + 1] = speed[k] * math.sin(a), speed[k] * math.cos(a)
        x, y, d = float(p[0]), float(p[1]), float(p[3])
        return np.array(sheet_rates(sg, x, y, d, -b, 0.0, b, v[0], v[1], v[2], v[3]))

    return rk4_step(rolling, 0.0, q, dt)
