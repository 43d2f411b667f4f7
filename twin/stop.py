"""Stopping a run on request: SIGINT and SIGTERM end it at the next sample, as a failure the
run's record carries (`Interrupted`), so that every output of what it had is still written.

The handler only notes the signal; the loop (`twin.loop.run_loop`) looks at the note once per
control period. Raising from the handler itself could land in the middle of a sink's own
bookkeeping (a handler runs between any two bytecodes) and leave, say, an MCAP chunk
half-written.
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

from twin.errors import SimulationError


class Interrupted(SimulationError):
    """The run was asked to stop (SIGINT or SIGTERM)."""


#: The signal received inside `stop_on_signals`, if any.
_stop: dict[str, int | None] = {"signum": None}


@contextmanager
def stop_on_signals() -> Iterator[None]:
    """Within the block, SIGINT and SIGTERM are noted for `check_stop` instead of killing."""

    def note(signum: int, frame: FrameType | None) -> None:
        _stop["signum"] = signum

    _stop["signum"] = None
    previous = {s: signal.signal(s, note) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        _stop["signum"] = None
        for s, handler in previous.items():
            signal.signal(s, handler)


def check_stop(time_s: float) -> None:
    """Raise `Interrupted` if a stopping signal arrived (inside `stop_on_signals`)."""
    if _stop["signum"] is not None:
        raise Interrupted(f"stopped by signal {_stop['signum']}", time_s=time_s)
