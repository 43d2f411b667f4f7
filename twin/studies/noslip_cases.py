"""The no-slip study's catalogue: its tolerances, its families and their cases, and the
scenario each case runs (a variation of the shipped `paper` scenario). See
`twin.studies.noslip` for what the study measures."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from twin.config import Scenario, load_scenario, parse_scenario, with_overrides

#: Tolerances of "the no-slip assumption holds" over a pass.
DIVERGENCE_TOL_M = 10e-6
DIVERGENCE_TOL_RAD = 1e-4
#: The paper's targets at the end of the closed loop (registration, buckle).
TARGET_X_M, TARGET_PHI_RAD, TARGET_DELTA_M = 20e-6, 1e-4, 1e-6
OPEN_LOOP_S = 0.08
#: The paper scenario's peak steering rate (analytic run: wheel 2, about 10 rad/s).
PEAK_STEER_RATE_RAD_S = 10.0
K_FULL = (20.0, 50.0, 100.0, 300.0, 1000.0, 1500.0, 3000.0, 10000.0)
K_QUICK = (50.0, 1500.0, 3000.0)
#: The families of cases (`twin study noslip --family`).
FAMILIES = ("traction", "closed loop", "open loop", "controllers")
#: The controllers family: the creep-robust controller's target range of K.
K_CONTROLLERS_FULL = (50.0, 100.0, 300.0, 1000.0)
K_CONTROLLERS_QUICK = (50.0, 1000.0)
#: The scenario each controller of the controllers family runs in.
CONTROLLER_SCENARIOS = {"paper": "paper", "creep-robust": "paper-creep-robust"}


@dataclass(frozen=True)
class Case:
    name: str
    family: str  # "traction", "closed loop", "open loop"
    manoeuvre: str  # "traction-along", ..., "closed-loop", "straight", "steer", "steer-rate"
    creep: str  # "physical" or "solver"
    k_n: float | None  # the creep coefficient (both directions), None for solver creep
    overrides: dict[str, Any] = field(default_factory=dict)  # "section.key" -> value
    steer_rad: float = 0.0  # "steer": both wheels at this angle; "steer-rate": ramp to it
    steer_rate_rad_s: float = PEAK_STEER_RATE_RAD_S
    start: str = "unsteered"  # the twin's wheels at t = 0 (`contact.start`)
    controller: str = "paper"  # a key of CONTROLLER_SCENARIOS

    @property
    def mu_n(self) -> float:
        return float(self.overrides.get("contact.nip_force_n", 2.0)) * float(
            self.overrides.get("contact.wheel_friction", 1.0)
        )


def scenario_for(case: Case, timestep_s: float = 1e-4) -> Scenario:
    """The paper scenario with the case's creep law and overrides at the given timestep."""
    overrides: dict[str, Any] = {
        "name": "noslip-" + case.name,
        "contact.creep": case.creep,
        "contact.start": case.start,
        "simulation.timestep_s": timestep_s,
        "simulation.control_period_s": 2 * timestep_s,
        "contact.contact_timeconst_s": 2 * timestep_s,
    }
    if case.creep == "solver":  # MuJoCo's own friction as it was tuned: discrete, impratio 100
        overrides["simulation.integrator"] = "discrete"
    elif case.k_n is not None:  # else the typical roller's at the nip force
        overrides["contact.creep_coefficient_along_n"] = case.k_n
        overrides["contact.creep_coefficient_across_n"] = case.k_n
    if case.family == "open loop":
        overrides.update({"initial.x_m": 0.0, "initial.phi_deg": 0.0, "duration_s": OPEN_LOOP_S})
    base = load_scenario(CONTROLLER_SCENARIOS[case.controller]).source_text
    text = with_overrides(base, {**overrides, **case.overrides})
    return parse_scenario(text, origin=f"study case {case.name!r}")


def cases(quick: bool) -> list[Case]:
    """The study's cases; `quick` keeps the ends of every sweep (CI runs it)."""
    ks = K_QUICK if quick else K_FULL
    out = [
        Case("traction-along-typical", "traction", "traction-along", "physical", None),
        Case("traction-across-typical", "traction", "traction-across", "physical", None),
        Case("traction-along-solver", "traction", "traction-along", "solver", None),
    ]
    if not quick:
        out.append(Case("traction-along-K300", "traction", "traction-along", "physical", 300.0))

    def closed(name: str, creep: str, k: float | None, n: float, start: str) -> Case:
        return Case(name, "closed loop", "closed-loop", creep, k, {"contact.nip_force_n": n},
                    start=start)  # fmt: skip

    for n in (2.0,) if quick else (1.0, 2.0, 5.0):
        for k in ks:
            out.append(closed(f"closed-loop-K{k:g}-muN{n:g}", "physical", k, n, "unsteered"))
        if not quick and n == 2.0:  # the same from the rolling equilibrium (toed in)
            for k in ks:
                name = f"closed-loop-K{k:g}-muN2-toed-in"
                out.append(closed(name, "physical", k, n, "rolling-equilibrium"))
        out.append(closed(f"closed-loop-solver-muN{n:g}", "solver", None, n, "unsteered"))
    controller_ks: tuple[float | None, ...] = (
        K_CONTROLLERS_QUICK if quick else (*K_CONTROLLERS_FULL, None)
    )
    for controller in CONTROLLER_SCENARIOS:
        for ck in controller_ks:
            out.append(
                Case(
                    f"controller-{controller}-K{'typical' if ck is None else f'{ck:g}'}",
                    "controllers",
                    "closed-loop",
                    "physical",
                    ck,
                    {"contact.nip_force_n": 2.0},
                    start="rolling-equilibrium",
                    controller=controller,
                )
            )
    open_ks = (47.0, 1000.0) if quick else (20.0, 47.0, 300.0, 1000.0)
    drag = {"contact.platen_drag_n": 0.5, "sheet.initial_buckle_m": 0.0}
    for speed in (0.5,) if quick else (0.25, 0.5, 1.0):
        v = {"initial.speed_m_s": speed, "reference.speed_m_s": speed, **drag}
        for k in open_ks:
            out.append(
                Case(f"straight-V{speed:g}-K{k:g}", "open loop", "straight", "physical", k, v)
            )
        out.append(Case(f"straight-V{speed:g}-solver", "open loop", "straight", "solver", None, v))
    for angle in (0.05,) if quick else (0.01, 0.05, 0.2):
        for k in open_ks:
            out.append(
                Case(
                    f"steer-{angle:g}rad-K{k:g}",
                    "open loop",
                    "steer",
                    "physical",
                    k,
                    dict(drag),
                    steer_rad=angle,
                )
            )
        out.append(
            Case(
                f"steer-{angle:g}rad-solver",
                "open loop",
                "steer",
                "solver",
                None,
                dict(drag),
                steer_rad=angle,
            )
        )
    for k in open_ks:
        out.append(
            Case(
                f"steer-rate-K{k:g}",
                "open loop",
                "steer-rate",
                "physical",
                k,
                dict(drag),
                steer_rad=0.2,
            )
        )
    return out
