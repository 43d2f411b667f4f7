"""Stopping a run on request: SIGINT and SIGTERM end it at the next sample, as a failure the
run's record carries (`Interrupted`), so that every output of what it had is still written.

The handler only notes the signal; the loop (`twin.engine.loop.run_loop`) looks at the note once per
control period. Raising from the handler itself could land in the middle of a sink's own
bookkeeping (a handler runs between any two bytecodes) and leave, say, an MCAP chunk
half-written. The one exception is a user's controller (`in_user_code`): while it runs, a
signal raises at once (the controller may never hand control back, e.g. a loop that waits
forever), and so does a call that overruns its time budget (`[controller] step_timeout_s`,
SIGALRM). Code that never returns to the interpreter (a compiled loop) can only be killed.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

from twin.core.errors import SimulationError


class Interrupted(SimulationError):
    """The run was asked to stop (SIGINT or SIGTERM)."""


class StepTimeout(SimulationError):
    """A user's controller call ran past its time budget."""


#: The signal received inside `stop_on_signals`, if any.
_stop: dict[str, int | None] = {"signum": None}
#: While a user's controller runs (`in_user_code`): the sample's time and the call's name.
_user: dict[str, Any] = {"time_s": None, "call": "", "timeout_s": 0.0}


@contextmanager
def stop_on_signals() -> Iterator[None]:
    """Within the block, SIGINT and SIGTERM are noted for `check_stop` instead of killing."""

    def note(signum: int, frame: FrameType | None) -> None:
        _stop["signum"] = signum
        if _user["time_s"] is not None:  # inside a user's controller: it may never return
            raise Interrupted(
                f"stopped by signal {signum} inside the {_user['call']}",
                time_s=_user["time_s"],
            )

    _stop["signum"] = None
    previous = {s: signal.signal(s, note) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        _stop["signum"] = None
        for s, handler in previous.items():
            signal.signal(s, handler)


def stop_requested() -> bool:
    """Whether a stopping signal arrived (inside `stop_on_signals`)."""
    return _stop["signum"] is not None


def check_stop(time_s: float) -> None:
    """Raise `Interrupted` if a stopping signal arrived (inside `stop_on_signals`)."""
    if _stop["signum"] is not None:
        raise Interrupted(f"stopped by signal {_stop['signum']}", time_s=time_s)


def _overran(signum: int, frame: FrameType | None) -> None:
    if _user["time_s"] is not None:  # else: the call returned as the timer fired
        raise StepTimeout(
            f"the {_user['call']} ran longer than [controller] step_timeout_s = "
            f"{_user['timeout_s']:g} s (raise it for a slow controller)",
            time_s=_user["time_s"],
        )


@contextmanager
def step_budget(timeout_s: float | None) -> Iterator[None]:
    """Within the block, `in_user_code` calls that run past `timeout_s` raise `StepTimeout`
    (SIGALRM: the main thread only; elsewhere, or with None, no budget is kept)."""
    if timeout_s is None or threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGALRM, _overran)
    _user["timeout_s"] = timeout_s
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)
        _user["timeout_s"] = 0.0


@contextmanager
def in_user_code(time_s: float, call: str) -> Iterator[None]:
    """A user's controller runs inside the block (`call` names it: "step of controller
    'paper'"): a stopping signal or an overrun of the `step_budget` raises inside it at once."""
    _user["time_s"], _user["call"] = time_s, call
    timed = _user["timeout_s"] > 0.0
    if timed:
        signal.setitimer(signal.ITIMER_REAL, _user["timeout_s"])
    try:
        yield
    finally:
        _user["time_s"] = None
        if timed:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
