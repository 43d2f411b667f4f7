"""The exception hierarchy: every error the twin raises on purpose is a `TwinError`.

The CLI maps `ConfigError` to exit code 2 (bad input) and every other `TwinError` to 1 (the run
failed), so callers can tell a typo in a scenario from a run that went wrong.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path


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
def writing(path: object, what: str = "write",
            staged: tuple[Path, Path] | None = None) -> Iterator[None]:  # fmt: skip
    """File-system errors inside the block as bad input naming the file (or `path`, for a
    write that carries no file name of its own) and the cause. `staged` (staging folder,
    output directory): a staged file is named where it would have been published."""
    try:
        yield
    except OSError as exc:
        if not exc.filename:
            where = f"{what} {str(path)!r}"
        else:
            where = f"write {published_name(exc.filename, staged)!r}"
        raise ConfigError(f"cannot {where}: {exc.strerror or exc}") from exc


def published_name(filename: object, staged: tuple[Path, Path] | None) -> str:
    """A file's name as a user looks for it: a staged file (`staged`: staging folder,
    output directory) where it would have been published."""
    name = Path(str(filename))
    if staged is not None and name.is_relative_to(staged[0]):
        name = staged[1] / name.relative_to(staged[0])
    return str(name)


#: What a user's controller may raise that ends the run as its failure, not the tool's:
#: SystemExit (`sys.exit` in a step) and a KeyboardInterrupt it raises itself included (a
#: Ctrl-C inside `stop_on_signals` arrives as `Interrupted`).
USER_FAILURES = (Exception, SystemExit, KeyboardInterrupt)


def describe_failure(exc: BaseException) -> str:
    """An exception as a user reads it: its type and message, sys.exit's code named."""
    if isinstance(exc, SystemExit):
        return f"SystemExit (sys.exit({exc.code!r}))"
    text = elided(str(exc))
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def elided(text: str, most: int = 400) -> str:
    """`text`, or its start and end around a count of what was left out when it is longer
    than `most` characters (a message quoting a million-entry list stays one line)."""
    if len(text) <= most:
        return text
    keep = most // 2
    return f"{text[:keep]} ...[{len(text) - 2 * keep} characters]... {text[-keep:]}"
