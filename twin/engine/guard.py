"""A controller as every loop runs it (`GuardedController`: each call inside the user-code
budget, every command checked, every failure a `ControllerError` naming the controller, the
time and the problem), built from a scenario (`build_controller`), and the run's whole number
of steps (`n_steps_for`). Below the loop (`twin.engine.loop`), which runs every plant through
it."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from controllers.interface import Command, Controller, Observation
from controllers.registry import build
from twin.config import Scenario
from twin.core.errors import USER_FAILURES, ConfigError, SimulationError, describe_failure
from twin.core.model import BuckleConvention
from twin.engine.stop import in_user_code

FloatArray = NDArray[np.float64]


class ControllerError(SimulationError):
    """The controller raised, or returned a command the loop cannot apply."""


def build_controller(scenario: Scenario, convention: BuckleConvention | None = None) -> Controller:
    """The scenario's controller on the analytic model of the given (or `[analytic]`)
    convention; a bad kind or parameter is a `ConfigError` naming it."""
    return build(
        scenario.controller_kind, scenario.model(convention), scenario.reference.trajectory(),
        scenario.controller_params,
    )  # fmt: skip


class GuardedController:
    """A controller as the loop runs it: every command checked, every failure named."""

    def __init__(self, controller: Controller, kind: str) -> None:
        self.controller, self.kind = controller, kind
        self.layout: dict[str, tuple[int, ...]] | None = None
        # The calls as a signal or the step budget names them (worded once, not every step).
        self._reset_call, self._step_call = (f"{call} of controller {kind!r}"
                                             for call in ("reset", "step"))  # fmt: skip

    def fail(self, time_s: float, problem: str) -> ControllerError:
        """The error of the controller's `problem` at `time_s` (a compiled law's too)."""
        return ControllerError(f"controller {self.kind!r}: {problem}", time_s=time_s)

    def reset(self, observation: Observation) -> None:
        try:
            with in_user_code(observation.time_s, self._reset_call):
                self.controller.reset(observation)
        except SimulationError:
            raise
        except USER_FAILURES as exc:
            raise self.fail(observation.time_s, f"reset raised {describe_failure(exc)}") from exc

    def no_command(self) -> tuple[FloatArray, dict[str, Any]]:
        """The sample of a step whose controller failed: u and every signal NaN."""
        nan = {k: np.full(shape, np.nan) for k, shape in (self.layout or {}).items()}
        return np.full(4, np.nan), nan

    def step(self, observation: Observation, period_s: float) -> tuple[FloatArray, dict[str, Any]]:
        """(u (4,), signals) checked: u finite of shape (4,); the same signal names and
        shapes (scalars or 1-D) every step."""
        t = observation.time_s
        try:
            with in_user_code(t, self._step_call):
                command = self.controller.step(observation, period_s)
        except SimulationError:
            raise  # the controller's own account of why it cannot act (e.g. a singular N)
        except USER_FAILURES as exc:
            raise self.fail(t, f"step raised {describe_failure(exc)}") from exc
        if not isinstance(command, Command):
            raise self.fail(t, f"step returned {type(command).__name__}, not a Command")
        try:
            u = np.array(command.u, dtype=float)
        except (TypeError, ValueError) as exc:
            raise self.fail(t, f"u is not numeric: {exc}") from exc
        if u.shape != (4,):
            raise self.fail(t, f"u has shape {u.shape}, not (4,) (th1dd, th2dd, phi1dd, phi2dd)")
        if not np.isfinite(u).all():
            raise self.fail(t, f"u is not finite: {u.tolist()}")
        signals: dict[str, Any] = {}
        for name, value in dict(command.signals).items():
            try:
                array = np.array(value, dtype=float)
            except (TypeError, ValueError) as exc:
                raise self.fail(t, f"signal {name!r} is not numeric: {exc}") from exc
            if array.ndim > 1 or not isinstance(name, str) or not name.isidentifier():
                raise self.fail(
                    t, f"signal {name!r}: signals are scalars or 1-D arrays named by identifiers"
                )
            signals[name] = array
        layout = {k: v.shape for k, v in signals.items()}
        if self.layout is None:
            self.layout = layout
        elif layout != self.layout:
            raise self.fail(t, f"signals changed from {self.layout} to {layout}")
        return u, signals


def n_steps_for(duration_s: float, step_s: float) -> int:
    """The whole number of steps that spans duration_s; the step must divide it."""
    n = round(duration_s / step_s)
    if n < 1 or abs(n * step_s - duration_s) > 1e-9 * duration_s:
        raise ConfigError(
            f"duration_s = {duration_s!r} is not an integer multiple of the step {step_s!r} s"
        )
    return n
