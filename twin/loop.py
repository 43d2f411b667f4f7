"""The loop that owns time: controller and plant composed, a run from a scenario to a record.

Any controller (`controllers.interface`: ``reset(observation)``, ``step(observation,
period_s) -> Command``) runs on either plant, sampled every `simulation.control_period_s` with
its command held:

- `run_analytic`: the analytic plant (`twin.plant_analytic.SampledPlant`, with or without the
  linear creep law). With ``[analytic] loop = "continuous"`` and the paper's controller, the
  paper's own simulation instead: the closed loop (eq 17 + the law + its DSC filter, 18
  states) integrated in continuous time by compiled fixed-step RK4 (`twin.closed_loop`;
  `twin.integrate` says why that method and step).
- `run_mujoco`: the MuJoCo twin, with the no-slip kinematics beside it.

The controller is wrapped in `GuardedController`: an exception, a non-finite command or one of
the wrong shape stops the run with a `ControllerError` that names the controller, the time and
the problem; the record keeps everything up to it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator, Sequence
from dataclasses import fields
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from controllers.creep_robust import CreepRobustController
from controllers.interface import Command, Controller, Observation
from controllers.paper import PaperController, singular_error
from controllers.registry import build
from twin.closed_loop import OK, PLANT_STATUS, WHEEL1_SINGULAR, ClosedLoop, sampled_fast
from twin.config import Scenario
from twin.errors import ConfigError, SimulationError
from twin.integrate import check_step, rk4_step
from twin.model import BuckleConvention, NipModel, sheet_rates
from twin.plant_analytic import N_STATE, AnalyticPlant, SampledPlant
from twin.trajectory import RunResult, Trajectory, TwinRecord

FloatArray = NDArray[np.float64]

#: Closed-loop state layout: [p (0:8), pdot (8:16), z (16:18)].
Z_SLICE = slice(N_STATE, N_STATE + 2)


class ControllerError(SimulationError):
    """The controller raised, or returned a command the loop cannot apply."""


def build_controller(scenario: Scenario, convention: BuckleConvention | None = None) -> Controller:
    """The scenario's controller on the analytic model of the given (or `[analytic]`)
    convention; a bad kind or parameter is a `ConfigError` naming it."""
    return build(
        scenario.controller_kind, scenario.model(convention), scenario.reference,
        scenario.controller_params,
    )  # fmt: skip


class GuardedController:
    """A controller as the loop runs it: every command checked, every failure named."""

    def __init__(self, controller: Controller, kind: str) -> None:
        self.controller, self.kind = controller, kind
        self.layout: dict[str, tuple[int, ...]] | None = None

    def _fail(self, time_s: float, problem: str) -> ControllerError:
        return ControllerError(f"controller {self.kind!r}: {problem}", time_s=time_s)

    def reset(self, observation: Observation) -> None:
        try:
            self.controller.reset(observation)
        except SimulationError:
            raise
        except Exception as exc:
            raise self._fail(
                observation.time_s, f"reset raised {type(exc).__name__}: {exc}"
            ) from exc

    def step(self, observation: Observation, period_s: float) -> tuple[FloatArray, dict[str, Any]]:
        """(u (4,), signals) checked: u finite of shape (4,); the same signal names and
        shapes (scalars or 1-D) every step."""
        t = observation.time_s
        try:
            command = self.controller.step(observation, period_s)
        except SimulationError:
            raise  # the controller's own account of why it cannot act (e.g. a singular N)
        except Exception as exc:
            raise self._fail(t, f"step raised {type(exc).__name__}: {exc}") from exc
        if not isinstance(command, Command):
            raise self._fail(t, f"step returned {type(command).__name__}, not a Command")
        try:
            u = np.array(command.u, dtype=float)
        except (TypeError, ValueError) as exc:
            raise self._fail(t, f"u is not numeric: {exc}") from exc
        if u.shape != (4,):
            raise self._fail(t, f"u has shape {u.shape}, not (4,) (th1dd, th2dd, phi1dd, phi2dd)")
        if not np.isfinite(u).all():
            raise self._fail(t, f"u is not finite: {u.tolist()}")
        signals: dict[str, Any] = {}
        for name, value in dict(command.signals).items():
            try:
                array = np.array(value, dtype=float)
            except (TypeError, ValueError) as exc:
                raise self._fail(t, f"signal {name!r} is not numeric: {exc}") from exc
            if array.ndim > 1 or not isinstance(name, str) or not name.isidentifier():
                raise self._fail(
                    t, f"signal {name!r}: signals are scalars or 1-D arrays named by identifiers"
                )
            signals[name] = array
        layout = {k: v.shape for k, v in signals.items()}
        if self.layout is None:
            self.layout = layout
        elif layout != self.layout:
            raise self._fail(t, f"signals changed from {self.layout} to {layout}")
        return u, signals


def closed_loop_initial_state(
    scenario: Scenario, plant: AnalyticPlant, controller: PaperController
) -> FloatArray:
    x0 = plant.initial_state(scenario.initial)
    z0 = controller.initial_filter_state(0.0, x0[:8], x0[8:])  # ERRATA item 16
    return np.concatenate([x0, z0])


def trajectory_from_states(
    controller: PaperController, time_s: FloatArray, states: FloatArray
) -> Trajectory:
    """Evaluate the controller on a whole continuous closed-loop run at once (batched)."""
    p, pdot, z = states[:, :8], states[:, 8:16], states[:, Z_SLICE]
    out = controller.evaluate(time_s, p, pdot, z)
    return Trajectory(
        time_s=time_s,
        p=p.copy(),
        pdot=pdot.copy(),
        u=out.u,
        reference=out.reference,
        reference_rate=np.broadcast_to(controller.reference.rates(), out.reference.shape).copy(),
        signals=out.signals(),
    )


def n_steps_for(duration_s: float, step_s: float) -> int:
    """The whole number of steps that spans duration_s; the step must divide it."""
    n = round(duration_s / step_s)
    if n < 1 or abs(n * step_s - duration_s) > 1e-9 * duration_s:
        raise ConfigError(
            f"duration_s = {duration_s!r} is not an integer multiple of the step {step_s!r} s"
        )
    return n


def run_analytic(scenario: Scenario, step_s: float | None = None, fast: bool = True) -> RunResult:
    """The scenario's controller on the analytic plant, from t = 0 to scenario.duration_s.

    A `SimulationError` half-way (a singular N, a non-finite state, a sliding nip) does not
    raise: the result carries it, with the trajectory up to the last good sample, so that
    every sink can still write what happened. `step_s` (continuous loop only) overrides
    `analytic.step_s`. The built-in controllers run sampled in compiled code (`fast`, equal
    to the generic Python loop to round-off, tested); any other controller through
    `run_sampled`.
    """
    controller = build_controller(scenario)
    if scenario.analytic.loop == "continuous":
        if type(controller) is not PaperController:
            raise ConfigError(
                f"analytic.loop = 'continuous' runs only controller.kind = 'paper' (the paper's "
                f"own simulation); {scenario.controller_kind!r} runs sampled: set analytic.loop "
                f"= 'sampled'"
            )
        return _run_continuous(scenario, controller, step_s)
    plant = SampledPlant(scenario)
    if fast and type(controller) in (PaperController, CreepRobustController):
        return _run_sampled_fast(scenario, controller, plant)  # type: ignore[arg-type]
    return run_sampled(scenario, controller, plant.reset, plant.step, plant="analytic")


def _run_sampled_fast(
    scenario: Scenario, controller: PaperController, plant: SampledPlant
) -> RunResult:
    period = scenario.simulation.control_period_s
    n_steps = n_steps_for(scenario.duration_s, period)
    plant.reset()
    start = time.perf_counter()
    p, pdot, u, signals, status, t_fail = sampled_fast(
        controller, plant.params, plant.state, n_steps, period, plant.substeps(period)
    )
    wall = time.perf_counter() - start
    error: SimulationError | None = None
    if status != OK:
        error = fast_error(status, t_fail, plant)
    time_s = np.arange(len(p), dtype=float) * period
    reference = scenario.reference
    trajectory = Trajectory(
        time_s=time_s, p=p, pdot=pdot, u=u, reference=reference.at(time_s),
        reference_rate=np.broadcast_to(reference.rates(), (len(time_s), 4)).copy(),
        signals=signals,
    )  # fmt: skip
    return RunResult(scenario, "analytic", trajectory, wall, error)


def fast_error(status: int, time_s: float, plant: SampledPlant) -> SimulationError:
    """The error of a compiled loop's status, worded as the generic loop words it."""
    if status >= PLANT_STATUS:
        try:
            plant._raise(status - PLANT_STATUS, time_s)
        except SimulationError as exc:
            return exc
    wheel = 1 if status == WHEEL1_SINGULAR else 2
    return singular_error(wheel, f"th{wheel}dot reached zero or crossed it", time_s)


def _run_continuous(
    scenario: Scenario, controller: PaperController, step_s: float | None
) -> RunResult:
    step_s = scenario.analytic.step_s if step_s is None else step_s
    n_steps = n_steps_for(scenario.duration_s, step_s)
    plant = AnalyticPlant(scenario.model())
    x0 = closed_loop_initial_state(scenario, plant, controller)
    check_step(step_s, min(controller.gains.tau_s))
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


def run_sampled(scenario: Scenario, controller: Controller, reset: Any, step: Any,
                plant: str) -> RunResult:  # fmt: skip
    """Any controller on a plant given by its `reset() -> measurement` and `step(u, period) ->
    measurement` (a measurement has time_s, p, pdot), every `simulation.control_period_s`."""
    period = scenario.simulation.control_period_s
    n_steps = n_steps_for(scenario.duration_s, period)
    guarded = GuardedController(controller, scenario.controller_kind)
    reference = scenario.reference
    rows: dict[str, list[Any]] = {"time_s": [], "p": [], "pdot": [], "u": []}
    signals: dict[str, list[Any]] = {}
    error: SimulationError | None = None
    start = time.perf_counter()
    meas = reset()
    try:
        guarded.reset(Observation(meas.time_s, meas.p, meas.pdot))
        for i in range(n_steps + 1):
            u, sig = guarded.step(Observation(meas.time_s, meas.p, meas.pdot), period)
            for key, value in (("time_s", meas.time_s), ("p", meas.p), ("pdot", meas.pdot),
                               ("u", u)):  # fmt: skip
                rows[key].append(value)
            for key, value in sig.items():
                signals.setdefault(key, []).append(value)
            if i == n_steps:
                break
            meas = step(u, period)
    except SimulationError as exc:
        error = exc
    wall = time.perf_counter() - start
    time_s = np.array(rows["time_s"], dtype=float)
    return RunResult(
        scenario=scenario,
        plant=plant,
        trajectory=Trajectory(
            time_s=time_s,
            p=np.array(rows["p"]).reshape(-1, 8),
            pdot=np.array(rows["pdot"]).reshape(-1, 8),
            u=np.array(rows["u"]).reshape(-1, 4),
            reference=reference.at(time_s),
            reference_rate=np.broadcast_to(reference.rates(), (len(time_s), 4)).copy(),
            signals={k: np.array(v) for k, v in signals.items()},
        ),
        wall_time_s=wall,
        error=error,
    )


class RowSink(Protocol):
    """A consumer of a run's samples as they happen (e.g. `twin.record.McapRecorder`)."""

    def write(self, row: dict[str, Any]) -> None: ...


def run_mujoco(scenario: Scenario, sinks: Sequence[RowSink] = ()) -> RunResult:
    """The scenario's controller in the MuJoCo step loop, at `simulation.control_period_s`.

    Each control period: measure the sheet and the nips, run the controller, hold its u while
    the physics steps. The controller's model has `simulation.controller_convention` (the
    validated, material sign by default). Beside it, the analytic kinematics (eqs 9-12, same
    convention) driven by the measured wheel states from the same initial state. A
    `SimulationError` half-way is carried in the result with everything recorded up to it.
    """
    # Imported here: the analytic path must not pay for loading MuJoCo.
    from twin.plant_mujoco import MujocoPlant

    period = scenario.simulation.control_period_s
    n_steps = n_steps_for(scenario.duration_s, period)
    convention = scenario.simulation.controller_convention
    guarded = GuardedController(build_controller(scenario, convention), scenario.controller_kind)
    model = scenario.model(convention)
    plant = MujocoPlant(scenario)
    rows: dict[str, list[Any]] = {k: [] for k in (*_TWIN_FIELDS, "signals")}
    error: SimulationError | None = None
    start = time.perf_counter()
    meas = plant.measure()
    side = SideBySide(model, meas, period)
    try:
        guarded.reset(Observation(meas.time_s, meas.p, meas.pdot))
        for i in range(n_steps + 1):
            u, signals = guarded.step(Observation(meas.time_s, meas.p, meas.pdot), period)
            # The sheet's 3-D section is only for the sinks' scenes: not computed without them.
            section = plant.sheet.section() if sinks else None
            row = twin_row(meas, u, signals, side, model, scenario.reference, section)
            for key in rows:
                rows[key].append(row[key])
            for sink in sinks:
                sink.write(row)
            if i == n_steps:
                break
            plant.step(u, period)
            meas = plant.measure()
            side.advance(meas, plant.period_mean)
    except SimulationError as exc:
        error = exc
    wall = time.perf_counter() - start
    signal_rows = rows.pop("signals")
    arrays = {k: np.array(v) for k, v in rows.items()}
    signals_out = {k: np.array([r[k] for r in signal_rows]) for k in guarded.layout or {}}
    trajectory = Trajectory(
        **{f.name: arrays[f.name] for f in fields(Trajectory) if f.name != "signals"},
        signals=signals_out,
    )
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
    f.name
    for cls in (Trajectory, TwinRecord)
    for f in fields(cls)
    if f.name not in (*_RUN_FIELDS, "signals")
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


def twin_row(meas: Any, u: FloatArray, signals: dict[str, Any], side: SideBySide,
             model: NipModel, reference: Any,
             section: FloatArray | None) -> dict[str, Any]:  # fmt: skip
    """One sample of a twin run: what the record keeps and what the sinks receive."""
    nips = meas.nips
    return {
        "time_s": meas.time_s,
        "p": meas.p,
        "pdot": meas.pdot,
        "u": u,
        "signals": signals,
        "reference": reference.at(meas.time_s),
        "reference_rate": np.array(reference.rates()),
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
            "signals": {k: v[i] for k, v in tr.signals.items()},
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
