"""The loop that owns time: controller and plant composed, a run from a scenario to a record.

`run_analytic` is the paper's simulation: the closed loop (eq 17 + the controller's law + its
DSC filter, 18 states) integrated in continuous time by compiled fixed-step RK4
(`twin.closed_loop`; `twin.integrate` says why that method and step).
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from controllers.paper import PaperController
from twin.closed_loop import ClosedLoop
from twin.config import Scenario
from twin.errors import ConfigError, SimulationError
from twin.integrate import check_step
from twin.plant_analytic import N_STATE, AnalyticPlant
from twin.trajectory import RunResult, Trajectory

FloatArray = NDArray[np.float64]

#: Closed-loop state layout: [p (0:8), pdot (8:16), z (16:18)].
Z_SLICE = slice(N_STATE, N_STATE + 2)


def build_controller(scenario: Scenario) -> PaperController:
    if scenario.controller_kind != "paper":  # validated in config; guard new kinds here
        raise ConfigError(f"controller.kind {scenario.controller_kind!r} is not implemented")
    return PaperController(scenario.model(), scenario.gains, scenario.reference)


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
