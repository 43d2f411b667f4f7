"""The exception hierarchy: every error the twin raises on purpose is a `TwinError`.

The CLI maps `ConfigError` to exit code 2 (bad input) and every other `TwinError` to 1 (the run
failed), so callers can tell a typo in a scenario from a run that went wrong.
"""

from __future__ import annotations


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
