"""Scenarios: TOML files checked into typed, frozen tables, one per concern.

Each section of a scenario is declared once below, as a `twin.core.schema.Table`: its keys, their
types and bounds, and their defaults. `parse_scenario` checks the whole file against the
declarations (`twin.core.schema.convert`: unknown keys, missing keys, wrong types and out-of-range
values raise `ConfigError` naming the key and the value), then the rules that tie keys of
different sections together (`_cross_checks`). Degrees appear only here (``phi_deg``);
everything past this module reads SI (`InitialState.phi_rad`, `ReferenceSection.trajectory()`).
"""

from __future__ import annotations

import enum
import functools
import math
import re
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

import msgspec
from msgspec import Meta

from twin.config.overrides import apply_overrides, dump_toml
from twin.config.sensing import SensingConfig, check_sensing
from twin.core.errors import ConfigError, elided
from twin.core.model import BuckleConvention, NipModel, Reference
from twin.core.schema import (
    AngleDeg,
    Finite,
    NonNegative,
    Positive,
    Table,
    Text,
    convert,
    parse_toml,
    read_text,
)
from twin.records.requirements import Requirement, check_requirements

#: Scenarios shipped with the package, loadable by name.
SCENARIO_PACKAGE = "twin.scenarios"


class Mechanism(Table, frozen=True):
    nip_half_span_m: Positive  # b: the nips are 2b apart
    wheel_radius_m: Positive  # r


class InitialState(Table, frozen=True):
    """Sheet state at t = 0 with both nips gripping it; wheels unsteered, rolling at V/r."""

    x_m: Finite
    y_m: Finite
    phi_deg: AngleDeg
    delta_m: Finite
    speed_m_s: Positive

    @property
    def phi_rad(self) -> float:
        return math.radians(self.phi_deg)


class ReferenceSection(Table, frozen=True):
    """`[reference]`: x_d, phi_d, delta_d constant; y_d(t) = y0_m + speed_m_s * t."""

    x_m: Finite
    y0_m: Finite
    speed_m_s: Positive
    phi_deg: AngleDeg
    delta_m: Finite

    def trajectory(self) -> Reference:
        """The reference in SI, as the loop, the controllers and the summary use it."""
        return Reference(
            x_m=self.x_m,
            y0_m=self.y0_m,
            speed_m_s=self.speed_m_s,
            phi_rad=math.radians(self.phi_deg),
            delta_m=self.delta_m,
        )


class AnalyticSettings(Table, frozen=True):
    """How the analytic plant is built and integrated (optional `[analytic]` section)."""

    #: RK4 step: 2.5 tau, inside RK4's stability bound; figures converged to 2.3e-6
    #: (docs/integration.md).
    step_s: Positive = 2.5e-4
    buckle_convention: BuckleConvention = BuckleConvention.PAPER
    #: "sampled": the controller runs every `simulation.control_period_s` with its command held,
    #: as on the twin (any controller); "continuous": the paper's own simulation, the paper's
    #: law inside the ODE with its DSC filter (only `controller.kind = "paper"`).
    loop: Literal["sampled", "continuous"] = "sampled"
    #: "none": the paper's no-slip model; "linear": each nip creeps by the twin's law (the
    #: first-order law of rolling contact inside the cone mu N, `twin.plants.analytic`), the
    #: sheet a rigid body and its buckle a mode of its own; sampled loop only.
    creep: Literal["none", "linear"] = "none"
    #: The buckle mode's mass and damping against the ruck theory's (`ruck_mass_kg`, the ruck
    #: moving through its equilibrium shapes; `ruck_damping_n_s_m`, its bending dissipation),
    #: identified on the twin (docs/model.md, "The analytic creep plant"): the twin's ruck
    #: answers the nips' 10-300 Hz forces lighter and more damped than its equilibrium shapes
    #: would (open loop, 0.13-0.43 times the mass, 3-7 times the damping, the fit moving with
    #: band and record), its excess taken up near the nips before the whole ruck moves. Closed
    #: loop, the analytic plant gives the twin's verdicts with 0.15 and 7: at the full mass its
    #: buckle rings under the paper's law at K = 3000 N and under creep-robust on the printer,
    #: below 5 times the damping under creep-robust at K 10-300 N, where the twin's does not.
    ruck_mass_factor: Positive = 0.15
    ruck_damping_factor: NonNegative = 7.0


class CreepMode(enum.Enum):
    PHYSICAL = "physical"  # F = K x creepage up to mu N, K stated (rolling-contact theory)
    SOLVER = "solver"  # MuJoCo's own soft friction (its creep is a solver artefact)


class SheetKind(enum.Enum):
    STRIPS = "strips"  # rigid strips hinged along travel (twin/plants/mujoco/sheets/strips.py)
    SHELL = "shell"  # a flexcomp dim=2 shell, elastic2d bending and stretching (sheets/shell.py)


#: Each strip hinge carries this many times its strip's own rotary inertia m w^2 / 12 as
#: armature: it halves the chain's fastest mode (neighbouring strips turning against each
#: other, `SheetConfig.zigzag_rate_rad_s`), whose spring MuJoCo integrates explicitly, and
#: changes the sheet's bending modes by nothing that survives refinement (a strip's rotary
#: inertia is itself an artefact of the strips; a plate's bending ignores it). Measured: without
#: it a 60-strip sheet never came to rest at h = 1e-4 s (a 50 um ruck: 3 cm/s of chatter after
#: 1 s); with it 120 strips settle every buckle from 1 um to 1 mm.
HINGE_ARMATURE_FACTOR = 3.0
#: The strip sheet is refused past this many radians of its fastest mode per physics step
#: (`zigzag_rate_rad_s` h). Settling alone tolerates 3.8 (6 did not settle), but a closed loop
#: does not: creep-robust on the paper scenario met every requirement with its figures
#: unchanged (min delta 4.94 um, steering peak 0.42-0.46 rad) up to 0.85 rad a step (80 strips
#: at 5e-5 s) and degraded past 0.96 (60 strips at 1e-4 s: min delta 3.70 um; 90 at 5e-5 s:
#: 3.68 um; 80 at 1e-4 s, 1.70 rad a step: 2.3 % sliding, failed; 100 at 1e-4 s lost the
#: sheet): the mode rings when a wheel crosses a hinge (a nip's normal force dropped to 0 for a
#: sample at 27 ms at 90 strips) and the buckle loop answers the ringing.
ZIGZAG_STEP_LIMIT = 0.9


class SheetConfig(Table, frozen=True):
    """The paper sheet (optional `[sheet]`). Default: A4 fed long edge first."""

    kind: SheetKind = SheetKind.STRIPS
    width_m: Positive = 0.297  # across the nips (x)
    length_m: Positive = 0.210  # along travel (y)
    grammage_g_m2: Positive = 80.0
    thickness_m: Positive = 1e-4
    youngs_modulus_pa: Positive = 4e9
    poisson_ratio: Annotated[float, Meta(ge=0.0, lt=0.5)] = 0.3
    #: The twin's sheet starts buckled by this much (excess length between the nips, m), settled
    #: into the heavy-elastica ruck that gravity makes of it, with the nips sticking (the
    #: sheet is naturally flat). A flat sheet on the platen cannot start a buckle without
    #: sliding: a small ruck pushes the nips apart hardest (2.1 N at 1.1 um, 1.39 N at 5 um;
    #: models/README.md, "The initial buckle"). The analytic plant starts from initial.delta_m.
    initial_buckle_m: NonNegative = 5e-6
    #: 45: the settled ruck pushes within 1 % of the heavy elastica from 1 to 500 um (30: -2.3 %
    #: at 5 um), and 90 still runs at the default timestep (models/README.md, "Discretisation").
    n_strips: Annotated[int, Meta(ge=4, le=400)] = 40
    #: Shell only: vertex rows along travel (the columns across are n_strips + 1).
    shell_rows: Annotated[int, Meta(ge=2, le=400)] = 11
    #: The sheet's reference point C (x, y, phi of the paper) is the material point on the
    #: sheet's centre line this far behind its leading edge, rigid with the flat part left of
    #: nip 1; x = 0 puts it midway between the nips.
    reference_from_leading_edge_m: NonNegative = 0.05
    #: Hinge damping as a fraction of hinge stiffness (s): paper's internal and air damping.
    hinge_damping_s: NonNegative = 1e-3

    @property
    def bending_rigidity_n_m(self) -> float:
        """D = E t^3 / (12 (1 - nu^2)), N m."""
        return self.youngs_modulus_pa * self.thickness_m**3 / (12.0 * (1.0 - self.poisson_ratio**2))

    def zigzag_rate_rad_s(self) -> float:
        """The strip chain's fastest mode, neighbours turning against each other about their
        centres: a strip's turn theta bends its two hinges by 2 theta, so I_eff theta'' =
        -4 k theta with k = D L / w and I_eff = (1 + HINGE_ARMATURE_FACTOR) m w^2 / 12:
        omega = sqrt(48 D / (rho (1 + c))) / w^2 (rho the grammage, w the strip width)."""
        w = self.width_m / self.n_strips
        rho = self.grammage_g_m2 * 1e-3
        return math.sqrt(
            48.0 * self.bending_rigidity_n_m / (rho * (1.0 + HINGE_ARMATURE_FACTOR))
        ) / (w * w)


class ContactConfig(Table, frozen=True):
    """Nip contact (optional `[contact]`)."""

    wheel_friction: Positive = 1.0  # wheel-paper Coulomb coefficient
    nip_force_n: Positive = 2.0  # downward load on each wheel
    platen_drag_n: NonNegative = 0.0  # drag of platen and baffles on the sheet, opposing motion
    idler_radius_m: Positive = 0.005  # the frictionless ball idler under each nip
    #: Soft-contact time constant of the nips and the platen; MuJoCo needs >= 2 timesteps.
    contact_timeconst_s: Positive = 2e-4
    #: How a nip creeps: "physical", the first-order law of rolling contact, (sigma / V) dF/dt
    #: + F = K x creepage up to the cone mu N (`twin.plants.mujoco.nip_law`, realised in MuJoCo's
    #: friction
    #: rows); "solver", MuJoCo's own soft friction, kept as the comparison (models/README.md,
    #: "Nip creep").
    creep: CreepMode = CreepMode.PHYSICAL
    #: K of one nip, N per unit creepage, along and across the wheel's heading. None: a typical
    #: rubber roller (twin.core.contact_theory.TYPICAL_ROLLER) at this scenario's nip_force_n.
    creep_coefficient_along_n: Positive | None = None
    creep_coefficient_across_n: Positive | None = None
    #: sigma of one nip, m: the distance rolled while the traction builds up to 1 - 1/e of a
    #: step in creepage (sigma = K / k_t, k_t the contact patch's tangential stiffness). None:
    #: the typical roller's at this scenario's nip_force_n (Mindlin's k_t; 3.2 mm along and
    #: 2.5 mm across at 2 N), whatever K is stated: the patch's size, not its stiffness.
    relaxation_length_along_m: Positive | None = None
    relaxation_length_across_m: Positive | None = None
    #: The twin's wheels at t = 0: "unsteered" (the paper's start), or "rolling-equilibrium":
    #: toed in by asin(F / K_across) so that the rolling nips hold the settled ruck against
    #: their creep (unsteered, a creeping nip drains it within a fraction of a millisecond at
    #: a rubber roller's K; models/README.md, "The initial buckle").
    start: Literal["unsteered", "rolling-equilibrium"] = "unsteered"

    @property
    def cone_n(self) -> float:
        """mu N: the most tangential force one nip can carry before it slides."""
        return self.wheel_friction * self.nip_force_n

    def creep_coefficients_n(self) -> tuple[float, float]:
        """(K_along, K_across) of one nip: the scenario's, or the typical roller's at its load."""
        from twin.core.contact_theory import TYPICAL_ROLLER

        along, across = TYPICAL_ROLLER.creep_coefficients_n(self.nip_force_n)
        return (
            along if self.creep_coefficient_along_n is None else self.creep_coefficient_along_n,
            across if self.creep_coefficient_across_n is None else self.creep_coefficient_across_n,
        )

    def relaxation_lengths_m(self) -> tuple[float, float]:
        """(sigma_along, sigma_across) of one nip: the scenario's, or the typical roller's at
        its load."""
        from twin.core.contact_theory import TYPICAL_ROLLER

        along, across = TYPICAL_ROLLER.relaxation_lengths_m(self.nip_force_n)
        return (
            along if self.relaxation_length_along_m is None else self.relaxation_length_along_m,
            across if self.relaxation_length_across_m is None else self.relaxation_length_across_m,
        )


class SimulationConfig(Table, frozen=True):
    """MuJoCo settings (optional `[simulation]`); chosen by measurement, models/README.md."""

    timestep_s: Positive = 5e-5
    control_period_s: Positive = 2e-4
    #: Euler: the constraint solve and the velocity update see the same dynamics, so the nips'
    #: law holds on the step MuJoCo takes (implicitfast integrates the wheels' servo damping
    #: implicitly after the solve: the along-heading slip then ran 10-15 % off the law while
    #: the traction changed, measured on a steering ramp; Euler 3-5 %). MuJoCo 4's "discrete"
    #: recomputes the rows inside mj_step2, which would overwrite the law.
    integrator: Literal["discrete", "implicitfast", "implicit", "Euler", "RK4"] = "Euler"
    cone: Literal["elliptic", "pyramidal"] = "elliptic"
    #: None: 100 for solver creep (keeps its creep small), 1 for physical creep. Physical creep
    #: does not depend on it: the nip law sets its friction rows' regularisation itself
    #: (`twin.plants.mujoco.nip_law`); it then only affects contacts with friction other than the
    #: nips (none).
    impratio: Annotated[float, Meta(ge=1.0, le=1.7976931348623157e308)] | None = None
    solver: Literal["Newton", "CG", "PGS"] = "Newton"
    iterations: Annotated[int, Meta(ge=1, le=10000)] = 50
    tolerance: Positive = 1e-10
    #: MuJoCo's no-slip post-pass (0 = off; measured to change nothing here, README).
    noslip_iterations: Annotated[int, Meta(ge=0, le=1000)] = 0
    #: The buckle-rate sign of the model inside the twin's controller and of its analytic
    #: side-by-side: "material", the sign the twin measures (toe-in buckles the sheet);
    #: "paper" runs the controller exactly as printed.
    controller_convention: BuckleConvention = BuckleConvention.MATERIAL


class ActuationConfig(Table, frozen=True):
    """Servo gains mapping the paper's inputs onto MuJoCo actuators (optional `[actuation]`).
    A key not stated is the model's own (models/nips.xml's default classes, the source of
    truth: 0.05, 20 and 0.02); `gains` gives the gains a run uses."""

    drive_kv: Positive | None = None  # N m s/rad: rolling-rate servo (time constant ~0.14 ms)
    steer_kp: Positive | None = None  # N m/rad: steering position servo (~1.7 krad/s)
    steer_kv: Positive | None = None  # N m s/rad: steering rate servo (damping ratio ~0.85)

    def gains(self) -> dict[str, float]:
        """Every gain as the run uses it: the stated ones, the model's for the rest."""
        from twin.core.model_files import mechanism_gains

        return {key: value if (value := getattr(self, key)) is not None else model
                for key, model in mechanism_gains().items()}  # fmt: skip


class SummaryConfig(Table, frozen=True):
    """How a run is judged (optional `[summary]`)."""

    #: The summary's `late` block covers this last fraction of the run: the window whose
    #: peak-to-peak and largest errors say whether the outputs have settled or oscillate.
    late_fraction: Annotated[float, Meta(gt=0.0, le=1.0)] = 0.25


#: The `[controller]` keys the loop reads; the others are the controller's parameters.
CONTROLLER_LOOP_KEYS = ("kind", "step_timeout_s")
#: The default budget of one controller call: generous (a first call may compile), finite
#: (a controller that hangs ends the run instead of the job).
STEP_TIMEOUT_S = 60.0


class Scenario(Table, frozen=True):
    """A whole scenario file. `[controller]` holds `kind` (a built-in name or "module:Class",
    `controllers.registry`) and the controller's own parameters, which the controller checks
    when it is built."""

    name: Text
    duration_s: Positive
    mechanism: Mechanism
    initial: InitialState
    reference: ReferenceSection
    controller: dict[str, Any]
    analytic: AnalyticSettings = msgspec.field(default_factory=AnalyticSettings)
    sheet: SheetConfig = msgspec.field(default_factory=SheetConfig)
    contact: ContactConfig = msgspec.field(default_factory=ContactConfig)
    simulation: SimulationConfig = msgspec.field(default_factory=SimulationConfig)
    actuation: ActuationConfig = msgspec.field(default_factory=ActuationConfig)
    summary: SummaryConfig = msgspec.field(default_factory=SummaryConfig)
    sensing: SensingConfig = msgspec.field(default_factory=SensingConfig)
    requirements: tuple[Requirement, ...] = ()
    #: The TOML text it was read from (recorded with every run); not a key of the file.
    source_text: str = ""

    @property
    def controller_kind(self) -> str:
        return str(self.controller["kind"])

    @property
    def controller_params(self) -> dict[str, Any]:
        """The `[controller]` keys other than the loop's own (kind, step_timeout_s): the
        controller's constructor arguments."""
        return {k: v for k, v in self.controller.items() if k not in CONTROLLER_LOOP_KEYS}

    @property
    def controller_step_timeout_s(self) -> float:
        """How long one call of the controller (reset, step) may run before the run ends as
        its failure (`[controller] step_timeout_s`)."""
        return float(self.controller.get("step_timeout_s", STEP_TIMEOUT_S))

    def model(self, convention: BuckleConvention | None = None) -> NipModel:
        """The analytic model: the `[analytic]` convention unless another is named."""
        return NipModel(
            self.mechanism.nip_half_span_m,
            self.mechanism.wheel_radius_m,
            self.analytic.buckle_convention if convention is None else convention,
        )


#: Integrators under which MuJoCo solves with the friction rows' regularisation and reference
#: that the physical creep law writes after `mj_step1` (`twin.plants.mujoco.nip_law`; MuJoCo 4's
#: "discrete"
#: recomputes them inside `mj_step2`).
PHYSICAL_CREEP_INTEGRATORS = ("implicitfast", "Euler")
#: Solvers that read the rows the law writes (PGS solves on J M^-1 J' + R, assembled inside
#: `mj_step1` before the law rotates and rewrites the rows).
PHYSICAL_CREEP_SOLVERS = ("Newton", "CG")


def check_period(control_period_s: float, timestep_s: float) -> int:
    """The number of physics steps per control period; it must be a whole number."""
    n = round(control_period_s / timestep_s)
    if n < 1 or abs(n * timestep_s - control_period_s) > 1e-9 * control_period_s:
        raise ConfigError(
            f"simulation.control_period_s = {control_period_s!r} must be an integer multiple "
            f"of simulation.timestep_s = {timestep_s!r}"
        )
    return int(n)


def _cross_checks(s: Scenario) -> None:
    """The rules that tie keys of different sections together."""
    sim, contact, sheet, ana = s.simulation, s.contact, s.sheet, s.analytic
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._+-]{0,99}", s.name):
        raise ConfigError(
            f"name must be a file name (it names the run's files): letters, digits and . _ + - "
            f"only, not starting with '.', at most 100 characters; got {s.name!r}"
        )
    kind = s.controller.get("kind")
    if not isinstance(kind, str) or not kind:
        raise ConfigError(
            "missing key controller.kind (a built-in controller, e.g. 'paper', or 'module:Class')"
            if kind is None
            else f"controller.kind must be a non-empty string, got {kind!r}"
        )
    timeout = s.controller.get("step_timeout_s", STEP_TIMEOUT_S)
    if (
        isinstance(timeout, bool)
        or not isinstance(timeout, int | float)
        or not math.isfinite(timeout)
        or timeout <= 0
    ):
        raise ConfigError(
            f"controller.step_timeout_s must be a positive number of seconds (how long one "
            f"controller call may run), got {elided(repr(timeout))}"
        )
    check_period(sim.control_period_s, sim.timestep_s)
    check_sensing(s.sensing, sim.control_period_s, s.mechanism.nip_half_span_m)
    if sheet.kind is SheetKind.SHELL and (
        contact.creep is CreepMode.PHYSICAL or sim.integrator != "discrete"
    ):
        raise ConfigError(
            f"sheet.kind = 'shell' needs contact.creep = 'solver' and simulation.integrator = "
            f"'discrete' (got {contact.creep.value!r}, {sim.integrator!r}): MuJoCo 4 integrates "
            f"flex elasticity only under 'discrete' (or explicitly), and the shell's sparse "
            f"constraint Jacobian cannot carry the physical creep law (twin/plants/mujoco/nips.py)"
        )
    if contact.creep is CreepMode.PHYSICAL:
        if sim.integrator not in PHYSICAL_CREEP_INTEGRATORS:
            raise ConfigError(
                f"simulation.integrator = {sim.integrator!r} cannot run contact.creep = "
                f"'physical': use one of {list(PHYSICAL_CREEP_INTEGRATORS)} (MuJoCo 4's "
                f"{sim.integrator!r} recomputes the friction rows' reference, which carries the "
                f"creep law), or contact.creep = 'solver'"
            )
        if sim.solver not in PHYSICAL_CREEP_SOLVERS:
            raise ConfigError(
                f"simulation.solver = {sim.solver!r} cannot run contact.creep = 'physical': use "
                f"one of {list(PHYSICAL_CREEP_SOLVERS)} (PGS solves a matrix assembled before "
                f"the creep law writes the nips' rows), or contact.creep = 'solver'"
            )
        if sim.cone != "elliptic":
            raise ConfigError(
                f"simulation.cone = {sim.cone!r} cannot run contact.creep = 'physical': the "
                f"creep law is realised in elliptic friction rows"
            )
    if sheet.kind is SheetKind.STRIPS:
        rate = sheet.zigzag_rate_rad_s()
        if rate * sim.timestep_s > ZIGZAG_STEP_LIMIT:
            most = int(sheet.n_strips * math.sqrt(ZIGZAG_STEP_LIMIT / (rate * sim.timestep_s)))
            raise ConfigError(
                f"sheet.n_strips = {sheet.n_strips} is too fine for simulation.timestep_s = "
                f"{sim.timestep_s!r}: the strip chain's fastest mode ({rate:.3g} rad/s) would "
                f"turn {rate * sim.timestep_s:.2f} rad a step, past the {ZIGZAG_STEP_LIMIT:g} at "
                f'which a closed loop stays converged (models/README.md, "Discretisation"); '
                f"use at most {most} strips at this timestep, or a smaller timestep"
            )
    if contact.contact_timeconst_s < 2.0 * sim.timestep_s:
        raise ConfigError(
            f"contact.contact_timeconst_s = {contact.contact_timeconst_s!r} must be at least "
            f"2 * simulation.timestep_s = {2.0 * sim.timestep_s!r} (MuJoCo's soft contacts are "
            f"unstable below that)"
        )
    if not sheet.reference_from_leading_edge_m < sheet.length_m:
        raise ConfigError(
            f"sheet.reference_from_leading_edge_m = {sheet.reference_from_leading_edge_m!r} "
            f"must be less than sheet.length_m = {sheet.length_m!r}"
        )
    b = s.mechanism.nip_half_span_m
    if not sheet.width_m > 2.0 * b:
        raise ConfigError(
            f"sheet.width_m = {sheet.width_m!r} must exceed the nip span 2 * nip_half_span_m = "
            f"{2.0 * b!r}: both nips must grip it"
        )
    if ana.creep == "linear" and ana.loop != "sampled":
        raise ConfigError(
            "analytic.creep = 'linear' needs analytic.loop = 'sampled' (the continuous closed "
            "loop is the paper's own no-slip simulation)"
        )
    for section in ("initial", "reference"):
        delta = getattr(s, section).delta_m
        if not delta > -2.0 * b:
            raise ConfigError(
                f"{section}.delta_m must be > -2 * nip_half_span_m = {-2.0 * b!r} (the paper "
                f"between the nips cannot be shorter than nothing), got {delta!r}"
            )
    if ana.step_s > s.duration_s:
        raise ConfigError(f"analytic.step_s = {ana.step_s!r} exceeds duration_s = {s.duration_s!r}")
    check_requirements(s.requirements)


def parse_scenario(text: str, origin: str = "<string>") -> Scenario:
    """Check TOML text into a `Scenario`; `origin` names the source in error messages."""
    return scenario_from_data(parse_toml(text, origin), text, origin)


def scenario_from_data(data: dict[str, Any], text: str, origin: str) -> Scenario:
    """A parsed scenario table checked into a `Scenario` whose source is `text`."""
    try:
        if "source_text" in data:  # a field of the object, not a key of the file
            raise ConfigError("unknown key source_text")
        scenario = convert({**data, "source_text": text}, Scenario)
        _cross_checks(scenario)
    except ConfigError as exc:
        raise ConfigError(f"{origin}: {exc}") from None
    return scenario


@functools.lru_cache(maxsize=8)
def _parsed(text: str) -> dict[str, Any]:
    return parse_toml(text, "base scenario")


def scenario_with_overrides(base_text: str, overrides: dict[str, Any], origin: str, *,
                            with_text: bool = True) -> Scenario:  # fmt: skip
    """`parse_scenario(with_overrides(base_text, overrides))` without reading the TOML again:
    a sweep's runs share one parsed base. `source_text` is the overridden scenario's TOML, as
    `with_overrides` writes it; with `with_text=False` it is left empty ("" as for a scenario
    built in code): a sweep's run records nothing and its row holds its overrides, and writing
    the TOML (tomli-w, 0.11 ms) was an eighth of the run's 1.4 ms of integration."""
    data = apply_overrides(_parsed(base_text), overrides)
    return scenario_from_data(data, dump_toml(data, overrides) if with_text else "", origin)


def shipped_scenarios() -> list[str]:
    """Names of the scenarios shipped with the package."""
    files = resources.files(SCENARIO_PACKAGE).iterdir()
    return sorted(f.name[: -len(".toml")] for f in files if f.name.endswith(".toml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a shipped scenario by name (e.g. ``paper``) or a TOML file by path."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists() or path.is_symlink():
        return parse_scenario(read_text(path, "scenario file"), origin=str(path))
    name = str(name_or_path)
    if name not in shipped_scenarios():
        raise ConfigError(
            f"unknown scenario {name!r}: not a file, and not one of {shipped_scenarios()}"
        )
    text = resources.files(SCENARIO_PACKAGE).joinpath(f"{name}.toml").read_text("utf-8")
    return parse_scenario(text, origin=f"scenario {name!r}")
