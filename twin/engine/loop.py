"""The loop that owns time: controller and plant composed, a run from a scenario to a record.

Any controller (`controllers.interface`: ``reset(observation)``, ``step(observation,
period_s) -> Command``) runs on any `Plant` through one loop, `run_loop`, sampled every
`simulation.control_period_s` with its command held:

- `run_analytic`: the analytic plant (`twin.plants.analytic.SampledPlant`, with or without the
  linear creep law). With ``[analytic] loop = "continuous"`` and the paper's controller, the
  paper's own simulation instead (`ContinuousPlant`): the closed loop (eq 17 + the law + its
  DSC filter, 18 states) integrated in continuous time by compiled fixed-step RK4
  (`twin.engine.closed_loop`; `twin.core.integrate` says why that method and step).
- `run_mujoco`: the MuJoCo twin, with the no-slip kinematics beside it.

A plant's backend either runs period by period (the loop calls the controller, or a built-in
law compiled, between periods) or, for a built-in law with nothing to call between periods,
offers its whole run in one compiled call (`Backend.whole_run`: the analytic plants'); either
way the loop fills the same table and hands its sinks the same blocks.

The controller is wrapped in `GuardedController`: an exception, a non-finite command or one of
the wrong shape stops the run with a `ControllerError` that names the controller, the time and
the problem; the record keeps everything up to it.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from controllers.interface import Controller, Observation
from controllers.paper import PaperController
from twin.config import Scenario
from twin.core.errors import ConfigError, SimulationError
from twin.core.model import TH1, TH2, NipModel
from twin.engine.blocks import block_samples
from twin.engine.guard import GuardedController, build_controller, n_steps_for
from twin.engine.stop import check_stop, step_budget
from twin.records.table import SampleTable
from twin.records.trajectory import RunResult, Trajectory, TwinRecord

if TYPE_CHECKING:  # the analytic plant's modules load numba: imported where they run
    from twin.plants.analytic import WholeRun
    from twin.plants.sensing import SheetGeometry

FloatArray = NDArray[np.float64]

#: Closed-loop state layout: [p (0:8), pdot (8:16), z (16:18)] (N_STATE = 16 of
#: `twin.plants.analytic`, then the DSC filter).
Z_SLICE = slice(16, 18)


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


def run_analytic(scenario: Scenario, step_s: float | None = None, fast: bool = True,
                 sinks: Sequence[BlockSink] = ()) -> RunResult:  # fmt: skip
    """The scenario's controller on the analytic plant, from t = 0 to scenario.duration_s,
    through `run_loop`: the sampled plant (`SampledPlant`), or with ``[analytic] loop =
    "continuous"`` the paper's own simulation (`ContinuousPlant`, the paper's law only;
    `step_s` overrides `analytic.step_s`). A built-in law runs its whole run compiled
    (`fast`; equal to the loop period by period to round-off, tested).

    A `SimulationError` half-way (a singular N, a non-finite state, a sliding nip) does not
    raise: the result carries it, with the trajectory up to the last good sample, so that
    every sink can still write what happened."""
    from twin.plants.analytic import ContinuousPlant, SampledPlant

    controller = build_controller(scenario)
    if scenario.analytic.loop == "continuous":
        if scenario.sensing.senses:
            raise ConfigError("[sensing] needs analytic.loop = 'sampled': the continuous closed "
                              "loop runs the paper's law on the truth, inside the ODE")  # fmt: skip
        return run_loop(scenario, ContinuousPlant(scenario, step_s), controller, sinks, fast)
    return run_loop(scenario, SampledPlant(scenario), controller, sinks, fast, scenario.model())


class Backend(Protocol):
    """How a plant runs the loop's periods, chosen by the plant (`Plant.backend`): the MuJoCo
    plant's compiled one (`twin.plants.mujoco.compiled.CompiledTwin`) or any plant's own
    Python (`twin.plants.backend.ReferenceBackend`). The loop owns time, the controller and the
    sinks; the backend measures into the table and steps."""

    #: Whether the loop may run a built-in law compiled (`controller.kernel()`) and hand its
    #: command over, instead of calling the controller's `step`.
    compiles: bool
    #: The plant's own columns of a row (name, width) and those that are booleans.
    layout: tuple[tuple[str, int], ...]
    flags: tuple[str, ...]
    #: The time between samples: the control period (the continuous closed loop's RK4 step).
    period_s: float

    def warm_up(self) -> None:
        """Load what the run's first period would (compiled code), off the run's clock."""
        ...

    def sheet_geometry(self, p: FloatArray) -> SheetGeometry:
        """The plant's sheet as `[sensing]`'s sensors see it at pose p (now)."""
        ...

    def whole_run(self) -> WholeRun | None:
        """The plant, reset, in the compiled form on which the loop runs a compiled law's
        whole run in one call (`twin.engine.closed_loop.run_whole`), or None: the plant runs
        period by period."""
        ...

    def measure(self, i: int, table: SampleTable, advance: bool) -> None:
        """Row i of the table: the plant's state now (`advance`: after a period, so the
        side-by-side kinematics advance too)."""
        ...

    def hold(self, u: FloatArray) -> None:
        """u is the command for the next period."""
        ...

    def step(self, u: FloatArray) -> None:
        """One control period with u held."""
        ...

    def finish(self, own: dict[str, Any], wall_s: float) -> TwinRecord | None:
        """The plant's record of the run from its own columns."""
        ...


class Plant(Protocol):
    """What the loop needs of a plant (`twin.plants.analytic.SampledPlant`,
    `twin.plants.mujoco.plant.MujocoPlant`): its name and the backend it runs on."""

    name: str  # "analytic" or "mujoco": the run's plant

    @property
    def initial_buckle_m(self) -> float:
        """The buckle a run starts with by design (an observer's prior; the nominal entry)."""
        ...

    def backend(self, fast: bool = True) -> Backend:
        """How the loop runs it (`fast`: compiled where the plant can)."""
        ...


class BlockSink(Protocol):
    """A consumer of a run's samples as they happen, in blocks (`twin.engine.blocks`: the
    keys of a sample row, each with a leading sample axis), e.g.
    `twin.outputs.recording.McapRecorder`, `twin.outputs.progress.ProgressSink`. The loop hands
    its sinks the same blocks whichever backend ran."""

    def write_block(self, block: dict[str, Any]) -> None: ...


def run_loop(scenario: Scenario, plant: Plant, controller: Controller,
             sinks: Sequence[BlockSink] = (), fast: bool = True,
             model: NipModel | None = None) -> RunResult:  # fmt: skip
    """The one loop: any controller on any plant, every `simulation.control_period_s`, on the
    backend the plant chooses (`fast`: compiled where it can). A built-in law runs compiled on
    a backend that `compiles` (its `KernelSpec`); any other controller is called each period
    through `GuardedController`. Every sample goes to the table and, in blocks
    (`block_samples`), to the sinks as it happens. A `SimulationError` half-way (the plant's or
    the controller's) does not raise: the result carries it with every sample up to it; one
    before the first command keeps the measured start as the run's one sample, its command
    NaN. With `[sensing]` the controller observes what its observer makes of the sensors'
    readings (`twin.engine.sensing`; `model`: the controller's, which the observer shares,
    the scenario's by default), period by period."""
    backend = plant.backend(fast)
    period = backend.period_s
    n_steps = n_steps_for(scenario.duration_s, period)
    reference = scenario.reference.trajectory()
    rate = np.array(reference.rates())
    guarded = GuardedController(controller, scenario.controller_kind)
    law = _compiled(controller) if backend.compiles else None
    sensing = None
    if scenario.sensing.senses:
        from twin.engine.sensing import Sensing, sensing_layout

        sensing = Sensing(scenario, scenario.model() if model is None else model,
                          plant.initial_buckle_m)  # fmt: skip
    extra = () if sensing is None else sensing_layout(scenario)
    table = SampleTable(n_steps + 1, backend.layout, scene=bool(sinks), bools=backend.flags,
                        extra=extra)  # fmt: skip
    sensed = [table.columns[name] for name, _ in extra]
    sig = np.zeros((n_steps + 1, 0 if law is None else law.compiled.signal_width))
    signal_rows: list[dict[str, Any]] = []

    def signals(start: int, stop: int) -> dict[str, FloatArray]:
        if law is not None:
            return law.compiled.signals(sig[start:stop])
        return {k: np.array([r[k] for r in signal_rows[start:stop]]) for k in guarded.layout or {}}

    def send(start: int, stop: int) -> int:
        block = table.block(start, stop, reference, rate, signals(start, stop))
        for sink in sinks:
            sink.write_block(block)
        return stop

    def observe(i: int, t: float, row: FloatArray, p: FloatArray,
                pdot: FloatArray) -> tuple[FloatArray, FloatArray]:  # fmt: skip
        """What the controller observes at sample i, recorded in the row's sensing columns."""
        assert sensing is not None
        last = table.u[i - 1] if i > 0 else np.zeros(4)
        seen, estimate, held = sensing.observe(i, t, p, pdot, backend.sheet_geometry(p), last)
        (a, b), (c, d), *readings = sensed
        row[a:b], row[c:d] = estimate.p, estimate.pdot
        for (start, _), value in zip(readings, held.tolist(), strict=True):
            row[start] = value
        return seen.p, seen.pdot

    def periods() -> tuple[int, int, SimulationError | None, float]:
        """The run period by period: (samples kept, samples sent, the failure, wall time)."""
        p_cols, pdot_cols, t_col = (table.columns[k] for k in ("p", "pdot", "time_s"))
        kept = sent = 0  # samples with their command; samples given to the sinks
        due = block_samples(n_steps + 1)  # the sample count at which the next block goes
        error: SimulationError | None = None
        try:
            backend.measure(0, table, advance=False)
            if law is not None:
                row = table.values[0]
                law.warm_up(period, row[p_cols[0] : p_cols[1]], row[pdot_cols[0] : pdot_cols[1]])
        except SimulationError as exc:
            error = exc
        start = time.perf_counter()
        try:
            with step_budget(scenario.controller_step_timeout_s):
                for i in range(0 if error is not None else n_steps + 1):
                    row = table.values[i]
                    t = float(row[t_col[0]])
                    p, pdot = row[p_cols[0] : p_cols[1]], row[pdot_cols[0] : pdot_cols[1]]
                    try:
                        check_stop(t)  # SIGINT / SIGTERM: the run ends here, recorded
                        if sensing is not None:
                            p, pdot = observe(i, t, row, p, pdot)
                        if law is not None:
                            law.step(i, t, period, p, pdot, table.u[i], sig[i], guarded)
                        else:
                            observation = Observation(t, p.copy(), pdot.copy())
                            if i == 0:
                                guarded.reset(observation)
                            u, step_signals = guarded.step(observation, period)
                            table.u[i] = u
                            signal_rows.append(step_signals)
                        backend.hold(table.u[i])
                    except SimulationError as exc:
                        if i > 0:
                            raise
                        # Stopped or failed before its first command: the measured start is
                        # still the run's one sample, its command NaN, so that every output
                        # has it.
                        error = exc
                        table.u[0], sig[0] = np.nan, np.nan
                        if law is None:
                            signal_rows.append(guarded.no_command()[1])
                    kept = table.filled = i + 1
                    if sinks and (kept >= due or i == n_steps or error is not None):
                        sent = send(sent, kept)
                        due = sent + block_samples(n_steps + 1 - sent)
                    if i == n_steps or error is not None:
                        break
                    backend.step(table.u[i])
                    backend.measure(i + 1, table, advance=True)
        except SimulationError as exc:
            error = exc
        return kept, sent, error, time.perf_counter() - start

    backend.warm_up()  # compiled code loaded before the clock starts
    whole = None if law is None or sensing is not None else backend.whole_run()
    if law is None or whole is None:
        kept, sent, error, wall = periods()
    else:  # no Python to call between periods: the whole run in one compiled call
        from twin.engine.closed_loop import run_whole

        start = time.perf_counter()
        error = run_whole(law.compiled, controller, whole, table, sig, n_steps)
        kept, sent, wall = table.filled, 0, time.perf_counter() - start
    table.filled = kept
    while sinks and sent < kept:  # the blocks of a whole run, or the rest of one that stopped
        sent = send(sent, min(kept, sent + block_samples(n_steps + 1 - sent)))
    time_s = table.column("time_s")
    sensed_names = [] if sensing is None else sensing.names
    trajectory = Trajectory(
        time_s=time_s, p=table.column("p"), pdot=table.column("pdot"), u=table.u[:kept].copy(),
        reference=reference.at(time_s), reference_rate=np.broadcast_to(rate, (kept, 4)).copy(),
        signals=signals(0, kept),
        estimate_p=None if sensing is None else table.column("estimate_p"),
        estimate_pdot=None if sensing is None else table.column("estimate_pdot"),
        measured={n: table.column(f"measured.{n}") for n in sensed_names},
    )  # fmt: skip
    own = {name: table.column(name) for name, _ in backend.layout}
    record = backend.finish(own, wall)
    flags = own.get("sliding") if record is None else None
    sliding = None if flags is None else np.asarray(flags, dtype=bool)
    return RunResult(scenario, plant.name, trajectory, wall, error, record, sliding)


class _Law:
    """A built-in law run compiled by the loop (`twin.engine.closed_loop.law_step`), with its
    state, and its failures worded as its Python controller words them."""

    def __init__(self, controller: Any, compiled: Any) -> None:
        from controllers.creep_robust import N_OBSERVER

        self.controller, self.compiled = controller, compiled
        self.state = np.zeros(2), np.zeros(2), np.zeros(N_OBSERVER), np.zeros(4)

    def warm_up(self, period: float, p: FloatArray, pdot: FloatArray) -> None:
        """Load the compiled law (numba's cache) with a sample of the start, on scratch state
        (the law's own state and the run's command untouched)."""
        from twin.engine.closed_loop import law_step

        c = self.compiled
        last_rates, z, observer, integral = (np.zeros_like(a) for a in self.state)
        law_step(c.law, c.params, c.extra, period, 0, 0.0, p, pdot, last_rates, z, observer,
                 integral, np.zeros(4), np.zeros(max(c.signal_width, 1)))  # fmt: skip

    def step(self, i: int, t: float, period: float, p: FloatArray, pdot: FloatArray,
             u: FloatArray, sig: FloatArray, guarded: GuardedController) -> None:  # fmt: skip
        from twin.engine.closed_loop import NOT_FINITE_COMMAND, OK, WHEEL1_SINGULAR, law_step

        c = self.compiled
        last_rates, z, observer, integral = self.state
        status = law_step(c.law, c.params, c.extra, period, i, t, p, pdot, last_rates, z,
                          observer, integral, u, sig)  # fmt: skip
        if status == OK:
            return
        if status == NOT_FINITE_COMMAND:
            raise guarded.fail(t, f"u is not finite: {u.tolist()}")
        from controllers.paper import crossing_error

        self.controller.check_rolling(t, float(pdot[TH1]), float(pdot[TH2]))  # one at rest
        wheel = 1 if status == WHEEL1_SINGULAR else 2
        raise crossing_error(wheel, float(pdot[TH1 + wheel - 1]), t)


def _compiled(controller: Controller) -> _Law | None:
    """The controller's law for the loop to run compiled, if it offers one (`KernelSpec`)."""
    from twin.engine.closed_loop import compiled_law

    compiled = compiled_law(controller)
    return None if compiled is None else _Law(controller, compiled)


def run_mujoco(scenario: Scenario, sinks: Sequence[BlockSink] = (), fast: bool = True) -> RunResult:
    """The scenario's controller on the MuJoCo twin. The controller's model has
    `simulation.controller_convention` (the validated, material sign by default); beside the
    twin, its no-slip kinematics and slip reconstruction (`twin.plants.mujoco.side_by_side`).
    The plant runs on its compiled backend where it can (`fast`, the strip sheet), else on its
    own Python, which the compiled backend is tested equal to."""
    # Imported here: the analytic path must not pay for loading MuJoCo.
    from twin.plants.mujoco.plant import MujocoPlant

    convention = scenario.simulation.controller_convention
    controller = build_controller(scenario, convention)
    return run_loop(scenario, MujocoPlant(scenario), controller, sinks, fast=fast,
                    model=scenario.model(convention))  # fmt: skip
