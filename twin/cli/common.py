"""What every command shares: exit codes, argument types, help texts, the summary's table and
the one-line messages of bad input and of a command that failed."""

from __future__ import annotations

import argparse
import math
import os
import sys
from typing import Any

from twin.core.errors import ConfigError, TwinError, elided
from twin.core.units import si
from twin.records.requirements import VALIDITY
from twin.records.summary import Summary, Verdict

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_REQUIREMENT, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


#: A run whose estimate passes this is announced before it starts.
NOTE_BYTES = 256 * 2**20


JUNIT_HELP = "write a JUnit XML report (one testcase per requirement or signal)"


FORCE_HELP = "clear --out first if it holds something else (default: refuse it)"


WRITE_INSIDE_HELP = (
    "write the output even inside a directory another twin command made (default: refuse)"
)


def number(text: str, kind: type[int] | type[float], what: str) -> Any:
    try:
        return kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what}, got {text!r}") from None


def tolerance(text: str) -> float:
    """A tolerance on the command line: a finite number >= 0."""
    value = number(text, float, "a tolerance is a finite number >= 0")
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"a tolerance is a finite number >= 0, got {text!r}")
    return value


def port(text: str) -> int:
    value = number(text, int, "a port is 0 (a free one) to 65535")
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"a port is 0 (a free one) to 65535, got {text!r}")
    return value


def count(text: str) -> int:
    value = number(text, int, "a count is a whole number >= 1")
    if value < 1:
        raise argparse.ArgumentTypeError(f"a count is a whole number >= 1, got {text!r}")
    return value


def fmt(value: Any, scale: float = 1.0, unit: str = "", digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    return f"{value * scale:.{digits}g} {unit}".rstrip()


def peak(b: Any) -> str:
    """The buckle's peak, and what a peak at t = 0 means."""
    text = f"{si(b.peak_m, 'm')} at {fmt(b.peak_time_s, unit='s')}"
    return text + " (the initial buckle: delta never rose above it)" if b.peak_time_s == 0 else text


def print_table(summary: Summary) -> None:
    b, st, fe = summary.buckle, summary.settling_time_s, summary.final_error
    rows = [
        ("scenario / plant", f"{summary.scenario} / {summary.plant}"),
        ("simulated", fmt(summary.duration_s, unit="s")),
        ("peak buckle", peak(b)),
        ("min buckle (t > 0)", si(b.min_m, "m")),
        ("stretched", str(b.stretched)),
        ("settling x, y, phi, delta",
         ", ".join(si(v, "s") for v in (st.x, st.y, st.phi, st.delta))),
        ("final error x, y", f"{si(fe.x_m, 'm')}, {si(fe.y_m, 'm')}"),
        ("final error phi, delta", f"{si(fe.phi_rad, 'rad')}, {si(fe.delta_m, 'm')}"),
        ("peak steer 1, 2",
         ", ".join(fmt(math.degrees(v), unit="deg") for v in summary.steer_peak_rad)),
        ("valid", str(summary.valid)),
        *twin_rows(summary),
        ("loop wall time", fmt(summary.wall_time_s, unit="s", digits=3)),
    ]  # fmt: skip
    width = max(len(k) for k, _ in rows)
    for key, value in rows:
        print(f"  {key:<{width}}  {value}")
    for warning in summary.warnings:
        print(f"  warning: {warning}")


def twin_rows(summary: Summary) -> list[tuple[str, str]]:
    if summary.slip is None or summary.model_divergence is None:
        return []
    s1, s2 = summary.slip["nip1"], summary.slip["nip2"]
    div, res = summary.model_divergence, summary.slip_reconstruction_residual
    creep, start = summary.creep or {}, summary.traction_at_start
    law = (f"physical, K {fmt(creep.get('coefficient_along_n'))} / "
           f"{fmt(creep.get('coefficient_across_n'))} N" if creep.get("mode") == "physical"
           else "solver (MuJoCo's own friction)")  # fmt: skip
    return [
        ("nip creep", law),
        ("traction at t = 0",
         f"{fmt(start.fraction_of_cone if start else None, 100, '%')} of mu N"),
        ("max slip ratio 1, 2", f"{fmt(s1.max_ratio)}, {fmt(s2.max_ratio)}"),
        ("sliding 1, 2", f"{s1.sliding_fraction:.1%}, {s2.sliding_fraction:.1%}"),
        ("twin - no-slip x, phi", f"{si(div.x_m, 'm')}, {si(div.phi_rad, 'rad')}"),
        ("twin - no-slip delta", si(div.delta_m, "m")),
        ("unexplained by slip x, delta",
         f"{si(res.x_m if res else None, 'm')}, {si(res.delta_m if res else None, 'm')}"),
        ("real-time factor", fmt(summary.real_time_factor, digits=3)),
    ]  # fmt: skip


def bad_input(exc: Exception) -> int:
    """Bad input's one line (a message quoting a huge value elided) and exit code 2."""
    print(f"twin: bad input: {elided(str(exc), 600)}", file=sys.stderr)
    return EXIT_BAD_INPUT


def command_failed(exc: TwinError, what: str) -> int:
    """The message and exit code of a command that raised: 2 for bad input, else 1."""
    if isinstance(exc, ConfigError):
        return bad_input(exc)
    print(f"twin: {what} failed: {exc}", file=sys.stderr)
    return EXIT_FAILED


def requirements_exit(verdicts: tuple[Verdict, ...]) -> int:
    """3 when a verdict failed (a requirement, or the run's validity), else 0."""
    requirements = [v for v in verdicts if v.name != VALIDITY]
    failed = [v.name for v in requirements if not v.passed]
    if failed:
        print(f"twin: {len(failed)} of {len(requirements)} requirements failed: {failed}",
              file=sys.stderr)  # fmt: skip
    invalid = [v.reason for v in verdicts if v.name == VALIDITY and not v.passed]
    for reason in invalid:
        print(f"twin: the run is not valid: {reason}", file=sys.stderr)
    return EXIT_REQUIREMENT if failed or invalid else EXIT_OK


def worker_count(requested: int, ray: str | None) -> int:
    """--workers checked, and capped at this machine's cores (more processes than cores only
    contend for them) unless the work goes to a Ray cluster."""
    if requested < 1:
        raise ConfigError(f"--workers must be >= 1, got {requested}")
    cores = os.cpu_count() or 1
    if ray is None and requested > cores:
        print(f"twin: warning: --workers {requested} capped at this machine's {cores} cores",
              file=sys.stderr)  # fmt: skip
        return cores
    return requested
