"""The exception hierarchy: every error the twin raises on purpose is a `TwinError`.

The CLI maps `ConfigError` to exit code 2 (bad input) and every other `TwinError` to 1 (the run
failed), so callers can tell a typo in a scenario from a run that went wrong.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator


class TwinError(Exception):
    """Base class of the twin's own errors."""


class ConfigError(TwinError, ValueError):
    """A scenario, a parameter or a command-line value is wrong; the message names it."""


class ModelError(TwinError):
    """A model cannot be built or loaded."""


class SimulationError(TwinError):
    """A run could not go on (non-finite state, solver warnings, a singular controller)."""

    def __init__(self, message: str, time_s: float | None = None) -> None:
        super().__init__(message if time_s is None else f"{message} (at t = {time_s:.6g} s)")
        self.time_s = time_s


class SingularControlError(SimulationError):
    """The linearising controller's N(x) is singular: a wheel's rolling speed reached zero."""


@contextlib.contextmanager
def writing(path: object, what: str = "write") -> Iterator[None]:
    """File-system errors inside the block as bad input naming `path` and the cause (a write
    that fails for a full disk carries no file name of its own)."""
    try:
        yield
    except OSError as exc:
        raise ConfigError(f"cannot {what} {str(path)!r}: {exc.strerror or exc}") from exc
