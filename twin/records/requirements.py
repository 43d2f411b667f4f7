"""Requirements: pass/fail bounds on a run's summary, stated in the scenario, judged after the
run, reported to the terminal, `summary.json` and JUnit XML.

A requirement names a metric, a dotted path into `summary.json` (`final_error.x_m`,
`slip.nip1.sliding_fraction`, `steer_peak_rad[1]`), and one or more bounds:
``max`` (value <= max), ``min`` (value >= min), ``abs_max`` (|value| <= abs_max),
``equals`` (value == equals; booleans and numbers). Paths are checked against the summary's
declaration (`twin.records.summary.Summary`) when the scenario is read; a metric that the plant does
not produce (a slip metric on the analytic plant) is refused before the run, and a metric
that is undefined in a run (null: a settling time never reached) fails its requirement.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from twin.core.errors import ConfigError, writing
from twin.core.schema import (
    Finite,
    Table,
    Text,
    convert,
    declared_type,
    parse_toml,
    to_builtins,
    value_at,
)
from twin.records.summary import (
    LOST_CONTACT_LIMIT,
    SLIDING_LIMIT,
    STEER_LIMIT_RAD,
    TWIN_FIELDS,
    Summary,
    Verdict,
)

#: The bounds a requirement can state.
REQUIREMENT_BOUNDS = ("max", "min", "abs_max", "equals")


class Requirement(Table, frozen=True):
    """One `[[requirements]]` table: a bound on a metric of the run's summary.json
    (`twin.records.requirements` checks the metric's path and judges it)."""

    name: Text  # unique in the scenario
    metric: Text  # dotted path into summary.json: "final_error.x_m", "steer_peak_rad[1]"
    max: Finite | None = None
    min: Finite | None = None
    abs_max: Finite | None = None
    equals: bool | Finite | None = None

    def bounds(self) -> dict[str, Any]:
        """The bounds it states, in `REQUIREMENT_BOUNDS` order."""
        return {k: v for k in REQUIREMENT_BOUNDS if (v := getattr(self, k)) is not None}

    def describe(self) -> str:
        symbols = {"max": "<=", "min": ">=", "abs_max": "|.| <=", "equals": "=="}
        return " and ".join(f"{symbols[k]} {v!r}" for k, v in self.bounds().items())


def metric_steps(metric: str) -> list[str | int]:
    """ "slip.nip1.sliding_fraction" -> ["slip", "nip1", "sliding_fraction"]; "a[1]" -> ["a", 1]."""
    if not re.fullmatch(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*|\[\d+\])*", metric):
        raise ConfigError(f"metric {metric!r} is not a dotted path (a.b.c, a[1])")
    return [int(i) if i else n for n, i in re.findall(r"([A-Za-z_]\w*)|\[(\d+)\]", metric)]


def check_requirements(requirements: tuple[Requirement, ...], where: str = "requirements") -> None:
    """Names unique, metrics that the summary declares (a number or a boolean), at least one
    bound of the metric's kind; `ConfigError` naming the requirement otherwise."""
    seen: set[str] = set()
    for i, req in enumerate(requirements):
        label = f"{where}[{i}] ({req.name!r})"
        if req.name in seen:
            raise ConfigError(f"{label}: the name is used twice; requirement names are unique")
        seen.add(req.name)
        info = declared_type(Summary, metric_steps(req.metric))
        kinds = {type(t).__name__ for t in getattr(info, "types", (info,))} - {"NoneType"}
        if not kinds or not kinds <= {"FloatType", "IntType", "BoolType"}:
            raise ConfigError(
                f"{label}: metric {req.metric!r} is not a number or a boolean of summary.json "
                f'(see docs/running.md, "Outputs", for its fields)'
            )
        bounds = req.bounds()
        if not bounds:
            raise ConfigError(f"{label}: no bound; state one of {list(REQUIREMENT_BOUNDS)}")
        if kinds == {"BoolType"} and set(bounds) != {"equals"}:
            raise ConfigError(f"{label}: metric {req.metric!r} is a boolean: only equals applies")
        if "equals" in bounds and isinstance(bounds["equals"], bool) != (kinds == {"BoolType"}):
            raise ConfigError(
                f"{label}: equals = {bounds['equals']!r} does not match metric {req.metric!r} "
                f"({'a boolean' if kinds == {'BoolType'} else 'a number'})"
            )


def check_plant(requirements: tuple[Requirement, ...], plant: str) -> None:
    """A metric only the twin produces cannot be judged on the analytic plant: bad input."""
    if plant == "mujoco":
        return
    for req in requirements:
        if metric_steps(req.metric)[0] in TWIN_FIELDS:
            raise ConfigError(
                f"requirement {req.name!r}: metric {req.metric!r} is produced only by the "
                f"mujoco plant, not the {plant} plant"
            )


#: Each bound a requirement can state, as a test of a value.
_BOUND_HOLDS = {
    "max": lambda v, b: v <= b,
    "min": lambda v, b: v >= b,
    "abs_max": lambda v, b: abs(v) <= b,
    "equals": lambda v, b: v == b,
}


def broken_bound(req: Requirement, value: bool | float) -> str:
    """The first of the requirement's bounds `value` breaks ("breaks max 1e-05"), or ""."""
    for op, bound in req.bounds().items():
        if not _BOUND_HOLDS[op](value, bound):
            return f"breaks {op} {bound!r}"
    return ""


def meets(requirements: tuple[Requirement, ...], values: dict[str, float]) -> bool:
    """Whether every requirement holds of `values` (metric -> value): the same bounds, judged
    by the same rule as `judge`, on figures a study derives from several runs (the no-slip
    study's divergence extrapolated to h -> 0) rather than one run's summary."""
    return all(not broken_bound(req, values[req.metric]) for req in requirements)


def judge(requirements: tuple[Requirement, ...], summary: Summary) -> tuple[Verdict, ...]:
    """Each requirement against the summary. On a run that did not complete every requirement
    fails: its figures describe only the part that ran (a run stopped at 3 ms still "holds the
    buckle")."""
    out = []
    for req in requirements:
        value = value_at(to_builtins(summary), metric_steps(req.metric), None)
        reason = ""
        if not summary.completed:
            reason = (f"the run did not complete (it stopped at t = {summary.duration_s:.4g} s "
                      f"of {summary.requested_duration_s:.4g} s)")  # fmt: skip
        elif value is None or (isinstance(value, float) and math.isnan(value)):
            reason = f"{req.metric} has no value in this run (null)"
        else:
            reason = broken_bound(req, value)
        out.append(
            Verdict(
                name=req.name,
                metric=req.metric,
                value=value,
                bound=req.describe(),
                passed=not reason,
                reason=reason,
            )
        )
    return tuple(out)


#: The name of the verdict every run gets besides its requirements (`validity`).
VALIDITY = "the run completed and is valid"


def validity(summary: Summary) -> Verdict:
    """The verdict every run gets, requirements or none: it completed and its `valid` holds
    (no wheel steered past 90 deg, the sheet never stretched, and on the twin no nip slid
    or lost contact past its limit); the reason names what broke it."""
    if not summary.completed:
        reason = f"the run did not complete: {summary.error}"
    elif not summary.valid:
        reason = "; ".join(invalid_because(summary)) or "valid is false"
    else:
        reason = ""
    return Verdict(
        name=VALIDITY, metric="valid", value=summary.valid, bound="== True",
        passed=not reason, reason=reason,
    )  # fmt: skip


def invalid_because(summary: Summary) -> list[str]:
    """What makes a completed run invalid, each in a few words with its figure."""
    why = []
    if summary.buckle.stretched:
        why.append(f"the sheet was stretched (min delta {summary.buckle.min_m:.3g} m)")
    for k, peak in enumerate(summary.steer_peak_rad):
        if peak > STEER_LIMIT_RAD:
            why.append(f"wheel {k + 1} steered past 90 deg (peak {math.degrees(peak):.1f} deg)")
    for name, nip in (summary.slip or {}).items():
        if nip.sliding_fraction > SLIDING_LIMIT:
            why.append(f"{name} slid {nip.sliding_fraction:.1%} of the run (limit "
                       f"{SLIDING_LIMIT:.0%})")  # fmt: skip
        if nip.lost_contact_fraction > LOST_CONTACT_LIMIT:
            why.append(f"{name} lost contact {nip.lost_contact_fraction:.1%} of the run")
    return why


def with_validity(verdicts: tuple[Verdict, ...], summary: Summary) -> tuple[Verdict, ...]:
    """`verdicts` and the run's `validity`: what a run is judged by at the command line (its
    exit code, its JUnit report: never without a test case, never passing an invalid run)."""
    return (*verdicts, validity(summary))


class RequirementsFile(Table, frozen=True):
    """A `--require` file: `[[requirements]]` tables only."""

    requirements: tuple[Requirement, ...] = ()


def parse_requirements(text: str, origin: str) -> tuple[Requirement, ...]:
    """`[[requirements]]` of a TOML file (`twin check --require`), checked."""
    try:
        reqs = convert(parse_toml(text, origin), RequirementsFile).requirements
        if not reqs:
            raise ConfigError(
                "holds no [[requirements]] table: nothing to judge (a run's validity is "
                "judged without one)"
            )
        check_requirements(reqs)
    except ConfigError as exc:
        raise ConfigError(f"{origin}: {exc}") from None
    return reqs


def print_verdicts(verdicts: tuple[Verdict, ...]) -> None:
    if not verdicts:
        return
    width = max(len(v.name) for v in verdicts)
    print("  requirements")
    for v in verdicts:
        mark = "pass" if v.passed else "FAIL"
        shown = "null" if v.value is None else f"{v.value:.6g}" if isinstance(v.value, float) \
            else str(v.value)  # fmt: skip
        print(f"    {mark}  {v.name:<{width}}  {v.metric} = {shown} ({v.bound})"
              + ("" if v.passed else f": {v.reason}"))  # fmt: skip


def junit_xml(suites: list[tuple[str, tuple[Verdict, ...], float]]) -> bytes:
    """JUnit XML: one testsuite per (name, verdicts, seconds), one testcase per requirement,
    the value and the bound in a failure's message."""
    root = ET.Element("testsuites")
    for name, verdicts, seconds in suites:
        suite = ET.SubElement(
            root, "testsuite", name=name, tests=str(len(verdicts)),
            failures=str(sum(not v.passed for v in verdicts)), errors="0", skipped="0",
            time=f"{seconds:.3f}",
        )  # fmt: skip
        for v in verdicts:
            case = ET.SubElement(suite, "testcase", classname=name, name=v.name, time="0")
            if not v.passed:
                message = f"{v.metric} = {v.value!r}: {v.reason}"
                failure = ET.SubElement(case, "failure", message=message, type="requirement")
                failure.text = f"{v.metric} = {v.value!r}; required {v.bound}"
    ET.indent(root)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"


def write_junit(path: Path, suites: list[tuple[str, tuple[Verdict, ...], float]]) -> None:
    """The report at `path`, written whole (a temporary name renamed into place)."""
    import os

    with writing(path, "write the JUnit report"):
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".partial")
        tmp.write_bytes(junit_xml(suites))
        os.replace(tmp, path)
