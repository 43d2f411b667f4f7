"""The loop that owns time: controller and plant composed, a run from a scenario to a record.

Any controller (`controllers.interface`: ``reset(observation)``, ``step(observation,
period_s) -> Command``) runs on any `Plant` through one loop, `run_loop`, sampled every
`simulation.control_period_s` with its command held:

- `run_analytic`: the analytic plant (`twin.plants.analytic.SampledPlant`, with or without the
  linear creep law). With ``[analytic] loop = "continuous"`` and the paper's controller, the
  paper's own simulation instead: the closed loop (eq 17 + the law + its DSC filter, 18
  states) integrated in continuous time by compiled fixed-step RK4 (`twin.engine.closed_loop`;
  `twin.core.integrate` says why that method and step).
- `run_mujoco`: the MuJoCo twin, with the no-slip kinematics beside it.

The controller is wrapped in `GuardedController`: an exception, a non-finite command or one of
the wrong shape stops the run with a `ControllerError` that names the controller, the time and
the problem; the record keeps everything up to it.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from controllers.interface import Controller, Observation
from controllers.paper import PaperController, singular_error
from twin.config import Scenario
from twin.core.errors import ConfigError, SimulationError
from twin.engine.blocks import RowBlocks, blocks_of
from twin.engine.guard import GuardedController, build_controller, n_steps_for
from twin.engine.stop import check_stop, step_budget
from twin.records.trajectory import RunResult, Trajectory, TwinRecord

if TYPE_CHECKING:  # the analytic plant's modules load numba: imported where they run
    from twin.plants.analytic import AnalyticPlant, SampledPlant

FloatArray = NDArray[np.float64]

#: Closed-loop state layout: [p (0:8), pdot (8:16), z (16:18)] (N_STATE = 16 of
#: `twin.plants.analytic`, then the DSC filter).
Z_SLICE = slice(16, 18)


def closed_loop_initial_state(
    scenario: Scenario, plant: AnalyticPlant, controller: PaperController
) -> FloatArray:
    x0 = plant.initial_state(scenario.initial)
    z0 = controller.initial_filter_state(0.0, x0[:8], x0[8:])  # docs/model.md, correction 16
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


def run_analytic(scenario: Scenario, step_s: float | None = None, fast: bool = True) -> RunResult:
    """The scenario's controller on the analytic plant, from t = 0 to scenario.duration_s.

    A `SimulationError` half-way (a singular N, a non-finite state, a sliding nip) does not
    raise: the result carries it, with the trajectory up to the last good sample, so that
    every sink can still write what happened. `step_s` (continuous loop only) overrides
    `analytic.step_s`. The built-in controllers run sampled in compiled code (`fast`, equal
    to `run_loop` to round-off, tested); any other controller through `run_loop`.
    """
    from twin.engine.closed_loop import compiled_law
    from twin.plants.analytic import SampledPlant

    controller = build_controller(scenario)
    compiled = compiled_law(controller)
    if scenario.analytic.loop == "continuous":
        if (
            compiled is None
            or compiled.spec.law != "paper"
            or not isinstance(controller, PaperController)
        ):
            raise ConfigError(
                f"analytic.loop = 'continuous' runs only controller.kind = 'paper' (the paper's "
                f"own simulation); {scenario.controller_kind!r} runs sampled: set analytic.loop "
                f"= 'sampled'"
            )
        return _run_continuous(scenario, controller, step_s)
    plant = SampledPlant(scenario)
    if fast and compiled is not None:
        return _run_sampled_fast(scenario, controller, plant)
    return run_loop(scenario, plant, controller)


def _run_sampled_fast(scenario: Scenario, controller: Controller, plant: SampledPlant) -> RunResult:
    from twin.engine.closed_loop import OK, sampled_fast

    period = scenario.simulation.control_period_s
    n_steps = n_steps_for(scenario.duration_s, period)
    plant.reset()
    start = time.perf_counter()
    p, pdot, u, signals, sliding, status, t_fail = sampled_fast(
        controller, plant.params, plant.state, n_steps, period, plant.substeps(period)
    )
    wall = time.perf_counter() - start
    error: SimulationError | None = None
    if status != OK:
        error = fast_error(status, t_fail, plant)
    time_s = np.arange(len(p), dtype=float) * period
    reference = scenario.reference.trajectory()
    trajectory = Trajectory(
        time_s=time_s, p=p, pdot=pdot, u=u, reference=reference.at(time_s),
        reference_rate=np.broadcast_to(reference.rates(), (len(time_s), 4)).copy(),
        signals=signals,
    )  # fmt: skip
    creeps = plant.creep is not None
    return RunResult(scenario, "analytic", trajectory, wall, error,
                     plant_sliding=sliding if creeps else None)  # fmt: skip


def fast_error(status: int, time_s: float, plant: SampledPlant) -> SimulationError:
    """The error of a compiled loop's status, worded as the generic loop words it."""
    from twin.engine.closed_loop import PLANT_STATUS, WHEEL1_SINGULAR

    if status >= PLANT_STATUS:
        return plant.error(status - PLANT_STATUS, time_s)
    wheel = 1 if status == WHEEL1_SINGULAR else 2
    return singular_error(wheel, f"th{wheel}dot reached zero or crossed it", time_s)


def _run_continuous(
    scenario: Scenario, controller: PaperController, step_s: float | None
) -> RunResult:
    from twin.core.integrate import check_step
    from twin.engine.closed_loop import ClosedLoop
    from twin.plants.analytic import AnalyticPlant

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


class Plant(Protocol):
    """What the loop needs of a plant (`twin.plants.analytic.SampledPlant`,
    `twin.plants.mujoco.plant.MujocoPlant`): a measurement has time_s, p and pdot."""

    name: str  # "analytic" or "mujoco": the run's plant

    def start(self) -> Any:
        """The measurement at t = 0 (reset if the plant has moved)."""
        ...

    def step(self, u: FloatArray, period_s: float) -> Any:
        """Hold u for one control period; the measurement at its end."""
        ...

    def sample(self, measurement: Any, scene: bool) -> dict[str, Any]:
        """The plant's own fields of a sample row (`scene`: the sinks draw a 3-D scene, so
        include the sheet's section)."""
        ...

    def finish(self, rows: dict[str, list[Any]], wall_s: float) -> TwinRecord | None:
        """The plant's own record of the run from its fields of every row."""
        ...


class BlockSink(Protocol):
    """A consumer of a run's samples as they happen, in blocks (`twin.engine.blocks`: the
    keys of a sample row, each with a leading sample axis), e.g.
    `twin.outputs.recording.McapRecorder`,
    `twin.outputs.progress.ProgressSink`. Every loop hands its sinks the same blocks."""

    def write_block(self, block: dict[str, Any]) -> None: ...


#: The fields of every sample row the loop itself fills (the rest are the plant's).
_LOOP_FIELDS = ("time_s", "p", "pdot", "u", "reference", "reference_rate")


def run_loop(scenario: Scenario, plant: Plant, controller: Controller,
             sinks: Sequence[BlockSink] = ()) -> RunResult:  # fmt: skip
    """The one loop: any controller on any plant, every `simulation.control_period_s`; each
    sample goes to the record and, in blocks (`RowBlocks`), to the sinks as it happens. A
    `SimulationError` half-way (the plant's or the controller's) does not raise: the result
    carries it with every sample up to it."""
    period = scenario.simulation.control_period_s
    n_steps = n_steps_for(scenario.duration_s, period)
    guarded = GuardedController(controller, scenario.controller_kind)
    reference = scenario.reference.trajectory()
    rate = np.array(reference.rates())
    rows: dict[str, list[Any]] = {}
    signal_rows: list[dict[str, Any]] = []
    blocks = RowBlocks(n_steps + 1, sinks)
    error: SimulationError | None = None
    start = time.perf_counter()
    meas = plant.start()
    try:
        with step_budget(scenario.controller_step_timeout_s):
            for i in range(n_steps + 1):
                try:
                    check_stop(meas.time_s)  # SIGINT / SIGTERM: the run ends here, recorded
                    observation = Observation(meas.time_s, meas.p, meas.pdot)
                    if i == 0:
                        guarded.reset(observation)
                    u, signals = guarded.step(observation, period)
                except SimulationError as exc:
                    if i > 0:
                        raise
                    # Stopped or failed before its first command: the measured start is still
                    # the run's one sample, its command NaN, so that every output has it.
                    error = exc
                    u, signals = guarded.no_command()
                row = {
                    "time_s": meas.time_s, "p": meas.p, "pdot": meas.pdot, "u": u,
                    "signals": signals, "reference": reference.at(meas.time_s),
                    "reference_rate": rate, **plant.sample(meas, scene=bool(sinks)),
                }  # fmt: skip
                for key, value in row.items():
                    if key not in ("signals", "section"):
                        rows.setdefault(key, []).append(value)
                signal_rows.append(signals)
                if sinks:
                    blocks.add(row)
                if i == n_steps or error is not None:
                    break
                meas = plant.step(u, period)
    except SimulationError as exc:
        error = exc
    wall = time.perf_counter() - start
    blocks.flush()  # the samples of a run that stopped early
    # (n, width) even when no sample was taken (n = 0).
    shapes = {"time_s": (-1,), "p": (-1, 8), "pdot": (-1, 8), "u": (-1, 4),
              "reference": (-1, 4), "reference_rate": (-1, 4)}  # fmt: skip
    arrays = {k: np.array(rows.get(k, []), dtype=float).reshape(shapes[k]) for k in _LOOP_FIELDS}
    trajectory = Trajectory(
        **arrays,
        signals={k: np.array([r[k] for r in signal_rows]) for k in guarded.layout or {}},
    )
    own = {k: v for k, v in rows.items() if k not in _LOOP_FIELDS}
    record = plant.finish(own, wall)
    sliding = None
    if record is None and "sliding" in own:
        sliding = np.array(own["sliding"], dtype=bool).reshape(-1, 2)
    return RunResult(scenario, plant.name, trajectory, wall, error, record, sliding)


def run_mujoco(scenario: Scenario, sinks: Sequence[BlockSink] = (), fast: bool = True) -> RunResult:
    """The scenario's controller on the MuJoCo twin. The controller's model has
    `simulation.controller_convention` (the validated, material sign by default); beside the
    twin, its no-slip kinematics and slip reconstruction (`twin.plants.mujoco.side_by_side`).

    With `fast` (and the strip sheet) the per-period work runs compiled (`twin.engine.fast_twin`,
    tested equal to the reference); otherwise, and for the shell sheet, the reference:
    `run_loop` on `MujocoPlant`."""
    # Imported here: the analytic path must not pay for loading MuJoCo.
    from twin.config import SheetKind
    from twin.plants.mujoco.plant import MujocoPlant

    controller = build_controller(scenario, scenario.simulation.controller_convention)
    plant = MujocoPlant(scenario)
    if fast and scenario.sheet.kind is SheetKind.STRIPS:
        from twin.engine.fast_twin import run_fast

        return run_fast(scenario, plant, controller, sinks)
    return run_loop(scenario, plant, controller, sinks)


def analytic_blocks(result: RunResult) -> Iterator[dict[str, Any]]:
    """The samples of an analytic run as the blocks its sinks take (`BlockSink`)."""
    from twin.engine.budget import estimate_run

    return blocks_of(list(analytic_rows(result)), estimate_run(result.scenario, "analytic").samples)


def analytic_rows(result: RunResult) -> Iterator[dict[str, Any]]:
    """The samples of an analytic run as sink rows; the sheet's section is drawn flat."""
    from twin.plants.analytic import flat_section

    tr, sheet = result.trajectory, result.scenario.sheet
    for i in range(len(tr)):
        yield {
            "time_s": float(tr.time_s[i]), "p": tr.p[i], "pdot": tr.pdot[i], "u": tr.u[i],
            "signals": {k: v[i] for k, v in tr.signals.items()},
            "reference": tr.reference[i], "reference_rate": tr.reference_rate[i],
            "section": flat_section(tr.p[i], sheet.width_m),  # as the plant draws it
        }  # fmt: skip
