"""Scenarios: TOML files validated into frozen dataclasses, one per concern.

A scenario is loaded by name (the files shipped in `twin/scenarios/`) or by path. Every key is
checked in one place: unknown keys, missing keys, wrong types and physically impossible values
raise `ConfigError` naming the key, the value and what is allowed. Degrees appear only here
(``phi_deg``); everything past this module is SI.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from controllers.paper import PaperGains, Reference
from twin.errors import ConfigError
from twin.model import BuckleConvention, NipModel

#: Scenarios shipped with the package, loadable by name.
SCENARIO_PACKAGE = "twin.scenarios"


@dataclass(frozen=True)
class Mechanism:
    nip_half_span_m: float  # b: the nips are 2b apart
    wheel_radius_m: float  # r


@dataclass(frozen=True)
class InitialState:
    """Sheet state at t = 0 with both nips gripping it; wheels unsteered, rolling at V/r."""

    x_m: float
    y_m: float
    phi_rad: float
    delta_m: float
    speed_m_s: float


@dataclass(frozen=True)
class AnalyticSettings:
    """How the analytic plant is built and integrated (optional `[analytic]` section)."""

    #: RK4 step: 2.5 tau, inside RK4's stability bound; figures converged to 2.3e-6 (README).
    step_s: float = 2.5e-4
    buckle_convention: BuckleConvention = BuckleConvention.PAPER


@dataclass(frozen=True)
class Scenario:
    name: str
    duration_s: float
    mechanism: Mechanism
    initial: InitialState
    reference: Reference
    controller_kind: str
    gains: PaperGains
    analytic: AnalyticSettings = field(default_factory=AnalyticSettings)
    #: The TOML text it was read from (recorded with every run).
    source_text: str = ""

    def model(self) -> NipModel:
        return NipModel(
            self.mechanism.nip_half_span_m,
            self.mechanism.wheel_radius_m,
            self.analytic.buckle_convention,
        )


# --------------------------------------------------------------------------- validation
def _number(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{key} must be a number, got {type(value).__name__} {value!r}")
    if not math.isfinite(value):
        raise ConfigError(f"{key} must be finite, got {value!r}")
    return float(value)


def _positive(key: str, value: Any) -> float:
    number = _number(key, value)
    if number <= 0.0:
        raise ConfigError(f"{key} must be > 0, got {value!r}")
    return number


def _string(key: str, value: Any) -> str:
    if not isinstance(value, str) or not value:
        raise ConfigError(f"{key} must be a non-empty string, got {value!r}")
    return value


def _numbers(length: int) -> Callable[[str, Any], list[float]]:
    def check(key: str, value: Any) -> list[float]:
        if not isinstance(value, list) or len(value) != length:
            raise ConfigError(f"{key} must be a list of {length} numbers, got {value!r}")
        return [_positive(f"{key}[{i}]", v) for i, v in enumerate(value)]

    return check


def _angle_deg(key: str, value: Any) -> float:
    number = _number(key, value)
    if not -90.0 < number < 90.0:
        raise ConfigError(f"{key} must lie in (-90, 90) degrees, got {value!r}")
    return math.radians(number)


def _convention(key: str, value: Any) -> BuckleConvention:
    allowed = [c.value for c in BuckleConvention]
    if value not in allowed:
        raise ConfigError(f"{key} must be one of {allowed}, got {value!r}")
    return BuckleConvention(value)


Spec = dict[str, tuple[Callable[[str, Any], Any], Any]]
_REQUIRED = object()


def _section(table: dict[str, Any], name: str, spec: Spec) -> dict[str, Any]:
    """Validate one table against {key: (checker, default or _REQUIRED)}."""
    if not isinstance(table, dict):
        raise ConfigError(f"[{name}] must be a table, got {table!r}")
    unknown = sorted(set(table) - set(spec))
    if unknown:
        raise ConfigError(f"unknown key(s) in [{name}]: {unknown}; allowed: {sorted(spec)}")
    out = {}
    for key, (check, default) in spec.items():
        full = f"{name}.{key}" if name else key
        if key in table:
            out[key] = check(full, table[key])
        elif default is _REQUIRED:
            raise ConfigError(f"missing key {full}")
        else:
            out[key] = default
    return out


_TOP: Spec = {
    "name": (_string, _REQUIRED),
    "duration_s": (_positive, _REQUIRED),
    "mechanism": (lambda k, v: v, _REQUIRED),
    "initial": (lambda k, v: v, _REQUIRED),
    "reference": (lambda k, v: v, _REQUIRED),
    "controller": (lambda k, v: v, _REQUIRED),
    "analytic": (lambda k, v: v, {}),
}
_MECHANISM: Spec = {
    "nip_half_span_m": (_positive, _REQUIRED),
    "wheel_radius_m": (_positive, _REQUIRED),
}
_INITIAL: Spec = {
    "x_m": (_number, _REQUIRED),
    "y_m": (_number, _REQUIRED),
    "phi_deg": (_angle_deg, _REQUIRED),
    "delta_m": (_number, _REQUIRED),
    "speed_m_s": (_positive, _REQUIRED),
}
_REFERENCE: Spec = {
    "x_m": (_number, _REQUIRED),
    "y0_m": (_number, _REQUIRED),
    "speed_m_s": (_positive, _REQUIRED),
    "phi_deg": (_angle_deg, _REQUIRED),
    "delta_m": (_number, _REQUIRED),
}
_CONTROLLER: Spec = {
    "kind": (_string, _REQUIRED),
    "k": (_numbers(4), _REQUIRED),
    "q": (_numbers(4), _REQUIRED),
    "tau_s": (_numbers(2), _REQUIRED),
    "c": (_numbers(2), _REQUIRED),
}
_ANALYTIC: Spec = {
    "step_s": (_positive, AnalyticSettings.step_s),
    "buckle_convention": (_convention, AnalyticSettings.buckle_convention),
}
CONTROLLER_KINDS = ("paper",)


def parse_scenario(text: str, origin: str = "<string>") -> Scenario:
    """Validate TOML text into a `Scenario`; `origin` names the source in error messages."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{origin}: not valid TOML: {exc}") from exc
    try:
        top = _section(data, "", _TOP)
        mech = _section(top["mechanism"], "mechanism", _MECHANISM)
        init = _section(top["initial"], "initial", _INITIAL)
        ref = _section(top["reference"], "reference", _REFERENCE)
        ctl = _section(top["controller"], "controller", _CONTROLLER)
        ana = _section(top["analytic"], "analytic", _ANALYTIC)
        if ctl["kind"] not in CONTROLLER_KINDS:
            raise ConfigError(
                f"controller.kind must be one of {list(CONTROLLER_KINDS)}, got {ctl['kind']!r}"
            )
        b = mech["nip_half_span_m"]
        if not init["delta_m"] > -2.0 * b:
            raise ConfigError(
                f"initial.delta_m must be > -2 * nip_half_span_m = {-2.0 * b!r} (the paper "
                f"between the nips cannot be shorter than nothing), got {init['delta_m']!r}"
            )
        if not ref["delta_m"] > -2.0 * b:
            raise ConfigError(f"reference.delta_m must be > {-2.0 * b!r}, got {ref['delta_m']!r}")
        step, duration = ana["step_s"], top["duration_s"]
        if step > duration:
            raise ConfigError(f"analytic.step_s = {step!r} exceeds duration_s = {duration!r}")
        return Scenario(
            name=top["name"],
            duration_s=duration,
            mechanism=Mechanism(**mech),
            initial=InitialState(
                x_m=init["x_m"],
                y_m=init["y_m"],
                phi_rad=init["phi_deg"],
                delta_m=init["delta_m"],
                speed_m_s=init["speed_m_s"],
            ),
            reference=Reference(
                x_m=ref["x_m"],
                y0_m=ref["y0_m"],
                speed_m_s=ref["speed_m_s"],
                phi_rad=ref["phi_deg"],
                delta_m=ref["delta_m"],
            ),
            controller_kind=ctl["kind"],
            gains=PaperGains(k=ctl["k"], q=ctl["q"], tau_s=ctl["tau_s"], c=ctl["c"]),
            analytic=AnalyticSettings(**ana),
            source_text=text,
        )
    except ConfigError as exc:
        raise ConfigError(f"{origin}: {exc}") from None


def shipped_scenarios() -> list[str]:
    """Names of the scenarios shipped with the package."""
    files = resources.files(SCENARIO_PACKAGE).iterdir()
    return sorted(f.name[: -len(".toml")] for f in files if f.name.endswith(".toml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a shipped scenario by name (e.g. ``paper``) or a TOML file by path."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ConfigError(f"scenario file {str(path)!r} does not exist")
        return parse_scenario(path.read_text(encoding="utf-8"), origin=str(path))
    name = str(name_or_path)
    if name not in shipped_scenarios():
        raise ConfigError(
            f"unknown scenario {name!r}: not a file, and not one of {shipped_scenarios()}"
        )
    text = resources.files(SCENARIO_PACKAGE).joinpath(f"{name}.toml").read_text("utf-8")
    return parse_scenario(text, origin=f"scenario {name!r}")
