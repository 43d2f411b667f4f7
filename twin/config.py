"""Scenarios: TOML files validated into frozen dataclasses, one per concern.

A scenario is loaded by name (the files shipped in `twin/scenarios/`) or by path. Every key is
checked in one place: unknown keys, missing keys, wrong types and physically impossible values
raise `ConfigError` naming the key, the value and what is allowed. Degrees appear only here
(``phi_deg``); everything past this module is SI.
"""

from __future__ import annotations

import enum
import math
import re
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import tomli_w

from twin.errors import ConfigError
from twin.model import BuckleConvention, NipModel, Reference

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
    #: "sampled": the controller runs every `simulation.control_period_s` with its command held,
    #: as on the twin (any controller); "continuous": the paper's own simulation, the paper's
    #: law inside the ODE with its DSC filter (only `controller.kind = "paper"`).
    loop: str = "sampled"
    #: "none": the paper's no-slip model; "linear": each nip creeps by the twin's law (slip =
    #: traction / K inside the cone mu N, `twin.plant_analytic.CreepLaw`), sampled loop only.
    creep: str = "none"


class CreepMode(enum.Enum):
    PHYSICAL = "physical"  # F = K x creepage up to mu N, K stated (rolling-contact theory)
    SOLVER = "solver"  # MuJoCo's own soft friction (its creep is a solver artefact)


class SheetKind(enum.Enum):
    STRIPS = "strips"  # rigid strips hinged along the travel direction (twin/sheets/strips.py)
    SHELL = "shell"  # a flexcomp dim=2 shell, elastic2d bending and stretching (sheets/shell.py)


@dataclass(frozen=True)
class SheetConfig:
    """The paper sheet (optional `[sheet]`). Default: A4 fed long edge first."""

    kind: SheetKind = SheetKind.STRIPS
    width_m: float = 0.297  # across the nips (x)
    length_m: float = 0.210  # along travel (y)
    grammage_g_m2: float = 80.0
    thickness_m: float = 1e-4
    youngs_modulus_pa: float = 4e9
    poisson_ratio: float = 0.3
    #: The twin's sheet starts buckled by this much (excess length between the nips, m), settled
    #: into the heavy-elastica ruck that gravity makes of it, with the nips sticking (the
    #: sheet is naturally flat). A flat sheet on the platen cannot start a buckle without
    #: sliding: a small ruck pushes the nips apart hardest (2.1 N at 1.1 um, 1.39 N at 5 um;
    #: models/README.md, "The initial buckle"). The analytic plant starts from initial.delta_m.
    initial_buckle_m: float = 5e-6
    n_strips: int = 30
    #: Shell only: vertex rows along travel (the columns across are n_strips + 1).
    shell_rows: int = 11
    #: The sheet's reference point C (x, y, phi of the paper) is the material point on the
    #: sheet's centre line this far behind its leading edge, rigid with the flat part left of
    #: nip 1; x = 0 puts it midway between the nips.
    reference_from_leading_edge_m: float = 0.05
    #: Hinge damping as a fraction of hinge stiffness (s): paper's internal and air damping,
    #: about 0.6 of critical for the chain's fastest strip mode (~1.2 krad/s).
    hinge_damping_s: float = 1e-3


@dataclass(frozen=True)
class ContactConfig:
    """Nip contact (optional `[contact]`)."""

    wheel_friction: float = 1.0  # wheel-paper Coulomb coefficient
    nip_force_n: float = 2.0  # downward load on each wheel
    platen_drag_n: float = 0.0  # drag of platen and baffles on the sheet, opposing its motion
    idler_radius_m: float = 0.005  # the frictionless ball idler under each nip
    #: Soft-contact time constant of the nips and the platen; MuJoCo needs >= 2 timesteps.
    contact_timeconst_s: float = 2e-4
    #: How a nip creeps: "physical", the linear rolling-contact law F = K x creepage up to the
    #: cone mu N (twin/nips.py maps it onto MuJoCo's friction rows); "solver", MuJoCo's own
    #: soft friction, kept as the comparison (models/README.md, "Nip creep").
    creep: CreepMode = CreepMode.PHYSICAL
    #: K of one nip, N per unit creepage, along and across the wheel's heading. None: a typical
    #: rubber roller (twin.contact_theory.TYPICAL_ROLLER) at this scenario's nip_force_n.
    creep_coefficient_along_n: float | None = None
    creep_coefficient_across_n: float | None = None
    #: The twin's wheels at t = 0: "unsteered" (the paper's start), or "rolling-equilibrium":
    #: toed in by asin(F / K_across) so that the rolling nips hold the settled ruck against
    #: their creep (unsteered, a creeping nip drains it within a fraction of a millisecond at
    #: a rubber roller's K; models/README.md, "The initial buckle").
    start: str = "unsteered"

    @property
    def cone_n(self) -> float:
        """mu N: the most tangential force one nip can carry before it slides."""
        return self.wheel_friction * self.nip_force_n

    def creep_coefficients_n(self) -> tuple[float, float]:
        """(K_along, K_across) of one nip: the scenario's, or the typical roller's at its load."""
        from twin.contact_theory import TYPICAL_ROLLER

        along, across = TYPICAL_ROLLER.creep_coefficients_n(self.nip_force_n)
        return (
            along if self.creep_coefficient_along_n is None else self.creep_coefficient_along_n,
            across if self.creep_coefficient_across_n is None else self.creep_coefficient_across_n,
        )


@dataclass(frozen=True)
class SimulationConfig:
    """MuJoCo settings (optional `[simulation]`); chosen by measurement, models/README.md."""

    timestep_s: float = 1e-4
    control_period_s: float = 2e-4
    #: implicitfast: MuJoCo 4's "discrete" integrator recomputes the constraint impedance inside
    #: mj_step2, which would overwrite the physical creep law's friction-row damping.
    integrator: str = "implicitfast"
    cone: str = "elliptic"
    #: None: 100 for solver creep (keeps its creep small); for physical creep the smallest
    #: value >= 1 that lets the mapping reach the scenario's K (twin/nips.py, `auto_impratio`).
    impratio: float | None = None
    solver: str = "Newton"
    iterations: int = 50
    tolerance: float = 1e-10
    #: MuJoCo's no-slip post-pass (0 = off; measured to change nothing here, README).
    noslip_iterations: int = 0
    #: The buckle-rate sign of the model inside the twin's controller and of its analytic
    #: side-by-side: "material", the sign the twin measures (toe-in buckles the sheet);
    #: "paper" runs the controller exactly as printed.
    controller_convention: BuckleConvention = BuckleConvention.MATERIAL


@dataclass(frozen=True)
class ActuationConfig:
    """Servo gains mapping the paper's inputs onto MuJoCo actuators (optional `[actuation]`)."""

    drive_kv: float = 0.05  # N m s/rad: rolling-rate servo (time constant ~0.14 ms)
    steer_kp: float = 20.0  # N m/rad: steering position servo (natural frequency ~1.7 krad/s)
    steer_kv: float = 0.02  # N m s/rad: steering rate servo (damping ratio ~0.85)


@dataclass(frozen=True)
class Scenario:
    name: str
    duration_s: float
    mechanism: Mechanism
    initial: InitialState
    reference: Reference
    #: `[controller] kind`: a built-in name or "module:Class" (`controllers.registry`).
    controller_kind: str
    #: The other keys of `[controller]`, as written: the controller's constructor arguments,
    #: validated by the controller itself when it is built.
    controller_params: dict[str, Any] = field(default_factory=dict)
    analytic: AnalyticSettings = field(default_factory=AnalyticSettings)
    sheet: SheetConfig = field(default_factory=SheetConfig)
    contact: ContactConfig = field(default_factory=ContactConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    actuation: ActuationConfig = field(default_factory=ActuationConfig)
    #: The TOML text it was read from (recorded with every run).
    source_text: str = ""

    def model(self, convention: BuckleConvention | None = None) -> NipModel:
        """The analytic model: the `[analytic]` convention unless another is named."""
        return NipModel(
            self.mechanism.nip_half_span_m,
            self.mechanism.wheel_radius_m,
            self.analytic.buckle_convention if convention is None else convention,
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


def _angle_deg(key: str, value: Any) -> float:
    number = _number(key, value)
    if not -90.0 < number < 90.0:
        raise ConfigError(f"{key} must lie in (-90, 90) degrees, got {value!r}")
    return math.radians(number)


def _non_negative(key: str, value: Any) -> float:
    number = _number(key, value)
    if number < 0.0:
        raise ConfigError(f"{key} must be >= 0, got {value!r}")
    return number


def _at_least_one(key: str, value: Any) -> float:
    number = _number(key, value)
    if number < 1.0:
        raise ConfigError(f"{key} must be >= 1, got {value!r}")
    return number


def _fraction(key: str, value: Any) -> float:
    number = _number(key, value)
    if not 0.0 <= number < 0.5:
        raise ConfigError(f"{key} must lie in [0, 0.5), got {value!r}")
    return number


def _count(low: int, high: int) -> Callable[[str, Any], int]:
    def check(key: str, value: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            raise ConfigError(f"{key} must be an integer in [{low}, {high}], got {value!r}")
        return value

    return check


def _choice(allowed: tuple[str, ...]) -> Callable[[str, Any], str]:
    def check(key: str, value: Any) -> str:
        if value not in allowed:
            raise ConfigError(f"{key} must be one of {list(allowed)}, got {value!r}")
        return str(value)

    return check


def _enum(kind: type[enum.Enum]) -> Callable[[str, Any], Any]:
    def check(key: str, value: Any) -> Any:
        allowed = [k.value for k in kind]
        if value not in allowed:
            raise ConfigError(f"{key} must be one of {allowed}, got {value!r}")
        return kind(value)

    return check


_sheet_kind = _enum(SheetKind)
_convention = _enum(BuckleConvention)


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
    "sheet": (lambda k, v: v, {}),
    "contact": (lambda k, v: v, {}),
    "simulation": (lambda k, v: v, {}),
    "actuation": (lambda k, v: v, {}),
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
_ANALYTIC: Spec = {
    "step_s": (_positive, AnalyticSettings.step_s),
    "buckle_convention": (_convention, AnalyticSettings.buckle_convention),
    "loop": (_choice(("sampled", "continuous")), AnalyticSettings.loop),
    "creep": (_choice(("none", "linear")), AnalyticSettings.creep),
}
_SHEET: Spec = {
    "kind": (_sheet_kind, SheetConfig.kind),
    "width_m": (_positive, SheetConfig.width_m),
    "length_m": (_positive, SheetConfig.length_m),
    "grammage_g_m2": (_positive, SheetConfig.grammage_g_m2),
    "thickness_m": (_positive, SheetConfig.thickness_m),
    "youngs_modulus_pa": (_positive, SheetConfig.youngs_modulus_pa),
    "poisson_ratio": (_fraction, SheetConfig.poisson_ratio),
    "initial_buckle_m": (_non_negative, SheetConfig.initial_buckle_m),
    "n_strips": (_count(4, 400), SheetConfig.n_strips),
    "shell_rows": (_count(2, 400), SheetConfig.shell_rows),
    "reference_from_leading_edge_m": (_non_negative, SheetConfig.reference_from_leading_edge_m),
    "hinge_damping_s": (_non_negative, SheetConfig.hinge_damping_s),
}
_CONTACT: Spec = {
    "wheel_friction": (_positive, ContactConfig.wheel_friction),
    "nip_force_n": (_positive, ContactConfig.nip_force_n),
    "platen_drag_n": (_non_negative, ContactConfig.platen_drag_n),
    "idler_radius_m": (_positive, ContactConfig.idler_radius_m),
    "contact_timeconst_s": (_positive, ContactConfig.contact_timeconst_s),
    "creep": (_enum(CreepMode), ContactConfig.creep),
    "creep_coefficient_along_n": (_positive, None),
    "creep_coefficient_across_n": (_positive, None),
    "start": (_choice(("unsteered", "rolling-equilibrium")), ContactConfig.start),
}
_SIMULATION: Spec = {
    "timestep_s": (_positive, SimulationConfig.timestep_s),
    "control_period_s": (_positive, SimulationConfig.control_period_s),
    "integrator": (_choice(("discrete", "implicitfast", "implicit", "Euler", "RK4")),
                   SimulationConfig.integrator),
    "cone": (_choice(("elliptic", "pyramidal")), SimulationConfig.cone),
    "impratio": (_at_least_one, None),
    "solver": (_choice(("Newton", "CG", "PGS")), SimulationConfig.solver),
    "iterations": (_count(1, 10000), SimulationConfig.iterations),
    "tolerance": (_positive, SimulationConfig.tolerance),
    "noslip_iterations": (_count(0, 1000), SimulationConfig.noslip_iterations),
    "controller_convention": (_convention, SimulationConfig.controller_convention),
}  # fmt: skip
_ACTUATION: Spec = {
    "drive_kv": (_positive, ActuationConfig.drive_kv),
    "steer_kp": (_positive, ActuationConfig.steer_kp),
    "steer_kv": (_positive, ActuationConfig.steer_kv),
}
#: Integrators under which MuJoCo keeps the friction rows' reference damping that the physical
#: creep law sets (measured, twin/nips.py).
PHYSICAL_CREEP_INTEGRATORS = ("implicitfast", "Euler")


def _controller_table(table: Any) -> dict[str, Any]:
    """`[controller]`: `kind` checked here; the other keys are the controller's to check."""
    if not isinstance(table, dict):
        raise ConfigError(f"[controller] must be a table, got {table!r}")
    if "kind" not in table:
        raise ConfigError(
            "missing key controller.kind (a built-in controller, e.g. 'paper', or 'module:Class')"
        )
    return {**table, "kind": _string("controller.kind", table["kind"])}


def check_period(control_period_s: float, timestep_s: float) -> int:
    """The number of physics steps per control period; it must be a whole number."""
    n = round(control_period_s / timestep_s)
    if n < 1 or abs(n * timestep_s - control_period_s) > 1e-9 * control_period_s:
        raise ConfigError(
            f"simulation.control_period_s = {control_period_s!r} must be an integer multiple "
            f"of simulation.timestep_s = {timestep_s!r}"
        )
    return int(n)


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
        ctl = _controller_table(top["controller"])
        ana = _section(top["analytic"], "analytic", _ANALYTIC)
        sheet = _section(top["sheet"], "sheet", _SHEET)
        contact = _section(top["contact"], "contact", _CONTACT)
        sim = _section(top["simulation"], "simulation", _SIMULATION)
        act = _section(top["actuation"], "actuation", _ACTUATION)
        check_period(sim["control_period_s"], sim["timestep_s"])
        if sheet["kind"] is SheetKind.SHELL and (
            contact["creep"] is CreepMode.PHYSICAL or sim["integrator"] != "discrete"
        ):
            raise ConfigError(
                "sheet.kind = 'shell' needs contact.creep = 'solver' and simulation.integrator "
                "= 'discrete' (got {!r}, {!r}): MuJoCo 4 integrates flex elasticity only under "
                "'discrete' (or explicitly), and the shell's sparse constraint Jacobian cannot "
                "carry the physical creep law (twin/nips.py)".format(
                    contact["creep"].value, sim["integrator"]
                )
            )
        if contact["creep"] is CreepMode.PHYSICAL:
            if sim["integrator"] not in PHYSICAL_CREEP_INTEGRATORS:
                raise ConfigError(
                    f"simulation.integrator = {sim['integrator']!r} cannot run contact.creep = "
                    f"'physical': use one of {list(PHYSICAL_CREEP_INTEGRATORS)} (MuJoCo 4's "
                    f"{sim['integrator']!r} recomputes the friction rows' damping, which carries "
                    f"the creep law), or contact.creep = 'solver'"
                )
            if sim["cone"] != "elliptic":
                raise ConfigError(
                    f"simulation.cone = {sim['cone']!r} cannot run contact.creep = 'physical': "
                    f"the creep law is mapped onto elliptic friction rows"
                )
        if contact["contact_timeconst_s"] < 2.0 * sim["timestep_s"]:
            raise ConfigError(
                f"contact.contact_timeconst_s = {contact['contact_timeconst_s']!r} must be at "
                f"least 2 * simulation.timestep_s = {2.0 * sim['timestep_s']!r} (MuJoCo's "
                f"soft contacts are unstable below that)"
            )
        if not sheet["reference_from_leading_edge_m"] < sheet["length_m"]:
            raise ConfigError(
                f"sheet.reference_from_leading_edge_m = {sheet['reference_from_leading_edge_m']!r}"
                f" must be less than sheet.length_m = {sheet['length_m']!r}"
            )
        if not sheet["width_m"] > 2.0 * mech["nip_half_span_m"]:
            raise ConfigError(
                f"sheet.width_m = {sheet['width_m']!r} must exceed the nip span "
                f"2 * nip_half_span_m = {2.0 * mech['nip_half_span_m']!r}: both nips must grip it"
            )
        if ana["creep"] == "linear" and ana["loop"] != "sampled":
            raise ConfigError(
                "analytic.creep = 'linear' needs analytic.loop = 'sampled' (the continuous "
                "closed loop is the paper's own no-slip simulation)"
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
            controller_kind=ctl.pop("kind"),
            controller_params=ctl,
            analytic=AnalyticSettings(**ana),
            sheet=SheetConfig(**sheet),
            contact=ContactConfig(**contact),
            simulation=SimulationConfig(**sim),
            actuation=ActuationConfig(**act),
            source_text=text,
        )
    except ConfigError as exc:
        raise ConfigError(f"{origin}: {exc}") from None


@dataclass(frozen=True)
class OverrideKey:
    """A key of a scenario as studies and sweeps name it: "name" (top level), "section.name",
    or one entry of a list, "section.name[i]"."""

    section: str | None
    name: str
    index: int | None

    @classmethod
    def parse(cls, key: str) -> OverrideKey:
        match = re.fullmatch(r"(?:([A-Za-z_][\w-]*)\.)?([A-Za-z_][\w-]*)(?:\[(\d+)\])?", key)
        if match is None:
            raise ConfigError(
                f"key {key!r} is not 'name', 'section.name' or 'section.name[i]' of a scenario"
            )
        section, name, index = match.groups()
        return cls(section, name, None if index is None else int(index))

    def table(self, data: dict[str, Any], create: bool) -> dict[str, Any]:
        """The table of `data` (a parsed scenario) that holds the key; `create` adds a
        missing section. A list entry must exist."""
        if self.section is None:
            table: Any = data
        elif create:
            table = data.setdefault(self.section, {})
        else:
            table = data.get(self.section)
        if not isinstance(table, dict):
            raise ConfigError(f"key {self!s}: {self.section!r} is not a table of the scenario")
        if self.index is not None:
            entries = table.get(self.name)
            if not isinstance(entries, list) or not self.index < len(entries):
                raise ConfigError(f"key {self!s}: {self.name!r} has no entry [{self.index}]")
        return table

    def __str__(self) -> str:
        where = self.name if self.section is None else f"{self.section}.{self.name}"
        return where if self.index is None else f"{where}[{self.index}]"


def with_overrides(text: str, overrides: dict[str, Any]) -> str:
    """Scenario TOML text with {"section.key": value} (or {"key": value}, or one list entry
    {"controller.k[3]": value}) replaced or added, for studies and sweeps; the result is
    validated when parsed, like any scenario. Written by tomli-w: types survive (an integer
    stays an integer, inf and nan stay TOML's inf and nan)."""
    data = tomllib.loads(text)
    for key, value in overrides.items():
        where = OverrideKey.parse(key)
        table = where.table(data, create=True)
        if where.index is None:
            table[where.name] = value
        else:
            table[where.name][where.index] = value
    try:
        return tomli_w.dumps(data)
    except TypeError as exc:
        raise ConfigError(f"overrides {overrides!r} cannot be written as TOML: {exc}") from exc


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
