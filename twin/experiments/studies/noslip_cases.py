"""The no-slip study's catalogue: its tolerances, its families and their cases, and the
scenario each case runs (a variation of a shipped scenario). See `twin.experiments.studies.noslip`
for what
the study measures."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import msgspec

from twin.config import Scenario, load_scenario, parse_scenario, with_overrides
from twin.config.scenario import ZIGZAG_STEP_LIMIT
from twin.records.requirements import Requirement

#: "The no-slip assumption holds" over a run: the twin within these of the no-slip
#: kinematics driven by its own wheels (`[[requirements]]` on summary.json's
#: `model_divergence`, judged by `twin.records.requirements` as every pass/fail is).
DIVERGENCE_TOL_M = 10e-6
DIVERGENCE_TOL_RAD = 1e-4
NO_SLIP_HOLDS = tuple(
    Requirement(name=f"no-slip kinematics hold in {q}", metric=f"model_divergence.{q}", max=tol)
    for q, tol in (("x_m", DIVERGENCE_TOL_M), ("y_m", DIVERGENCE_TOL_M),
                   ("phi_rad", DIVERGENCE_TOL_RAD), ("delta_m", DIVERGENCE_TOL_M))
)  # fmt: skip
OPEN_LOOP_S = 0.08
#: The paper scenario's peak steering rate (analytic run: wheel 2, about 10 rad/s).
PEAK_STEER_RATE_RAD_S = 10.0
#: The families of cases (`twin study noslip --family`).
FAMILIES = ("traction", "controllers", "open loop", "media")
#: The controllers the closed-loop families compare.
CONTROLLERS = ("paper", "creep-robust")

#: The closed-loop discretisations: the scenario's own (n strips, timestep h), twice the
#: strips, half the timestep (control period kept: it is the controller's). A verdict is
#: *converged* when all three give it.
DISCRETISATIONS = ("n,h", "2n,h", "n,h/2")


def _roller(k: float | None = None, ratio: float = 1.0, sigma: float = 1.0,
            mu_n: float = 2.0) -> dict[str, Any]:  # fmt: skip
    """A roller of the acceptance matrix as overrides: K along (None: the typical roller's at
    the load), K_across / K_along, the relaxation lengths over the typical roller's, mu N (mu
    = 1)."""
    from twin.core.contact_theory import TYPICAL_ROLLER

    out: dict[str, Any] = {"contact.nip_force_n": mu_n}
    along, _ = TYPICAL_ROLLER.creep_coefficients_n(mu_n)
    if k is not None or ratio != 1.0:
        base = along if k is None else k
        out["contact.creep_coefficient_along_n"] = base
        out["contact.creep_coefficient_across_n"] = base * ratio
    if sigma != 1.0:
        s_along, s_across = TYPICAL_ROLLER.relaxation_lengths_m(mu_n)
        out["contact.relaxation_length_along_m"] = s_along * sigma
        out["contact.relaxation_length_across_m"] = s_across * sigma
    return out


def rollers(quick: bool) -> dict[str, dict[str, Any]]:
    """The acceptance matrix of issue 23 (docs/model.md): K from 10 to 3000 N, isotropic and
    with K_across = 0.6 K_along; the relaxation length at 0.5x and 3x and mu N at 1.5 and 5 N at
    K = 10 N, the typical roller and 3000 N; three corners; MuJoCo's own friction. "typical" is
    the typical rubber roller's K (47 / 36 N at 2 N). `quick`: K 10 N, typical, 3000 N."""
    if quick:
        return {"K10": _roller(10.0), "typical": _roller(), "K3000": _roller(3000.0)}
    out: dict[str, dict[str, Any]] = {}
    for k in (10.0, None, 100.0, 300.0, 1000.0, 3000.0):
        label = "typical" if k is None else f"K{k:g}"
        out[label] = _roller(k)
        out[f"{label}-aniso0.6"] = _roller(k, 0.6)
    for k in (10.0, None, 3000.0):
        label = "typical" if k is None else f"K{k:g}"
        for sigma in (0.5, 3.0):
            out[f"{label}-sigma{sigma:g}x"] = _roller(k, sigma=sigma)
        for mu_n in (1.5, 5.0):
            out[f"{label}-muN{mu_n:g}"] = _roller(k, mu_n=mu_n)
    out["K10-aniso0.6-sigma3x-muN1.5"] = _roller(10.0, 0.6, 3.0, 1.5)
    out["typical-aniso0.6-sigma3x-muN1.5"] = _roller(None, 0.6, 3.0, 1.5)
    out["K3000-aniso0.6-sigma0.5x-muN5"] = _roller(3000.0, 0.6, 0.5, 5.0)
    out["solver"] = {"contact.creep": "solver", "simulation.integrator": "discrete"}
    return out


#: The media family: grammages (g/m^2); thickness in proportion (0.1 mm at 80 g/m^2), the same
#: modulus, so the rigidity grows as grammage^3.
GRAMMAGES_FULL = (60.0, 80.0, 100.0, 120.0, 160.0, 200.0)
GRAMMAGES_QUICK = (80.0, 200.0)
#: Nip forces tried per medium, lowest first: a medium runs at the first that is feasible.
MEDIA_NIP_FORCES_N = (2.0, 5.0)
#: A ruck must lie between the nips with room to spare: its length at most this share of 2b.
RUCK_SPAN_FRACTION = 0.9


@dataclass(frozen=True)
class Case:
    name: str
    family: str  # one of FAMILIES
    manoeuvre: str  # "traction-along", "step-along", ..., "closed-loop", "straight", "steer"
    creep: str  # "physical" or "solver"
    k_n: float | None  # the creep coefficient (both directions); None: the scenario's
    overrides: dict[str, Any] = field(default_factory=dict)  # "section.key" -> value
    steer_rad: float = 0.0  # "steer": both wheels at this angle; "steer-rate": ramp to it
    steer_rate_rad_s: float = PEAK_STEER_RATE_RAD_S
    start: str = "rolling-equilibrium"  # the twin's wheels at t = 0 (`contact.start`)
    controller: str = "paper"  # one of CONTROLLERS ("none": a medium refused as infeasible)
    roller: str = ""  # the controllers family: a key of `rollers`
    base: str = "paper"  # the shipped scenario the case varies
    discretisations: tuple[str, ...] = DISCRETISATIONS  # closed loop: which to run
    medium: dict[str, Any] = field(default_factory=dict)  # the media family: `medium`

    @property
    def mu_n(self) -> float:
        return float(self.overrides.get("contact.nip_force_n", 2.0)) * float(
            self.overrides.get("contact.wheel_friction", 1.0)
        )


def scenario_for(case: Case, discretisation: str = "n,h") -> Scenario:
    """The case's base scenario with its creep law, overrides and controller, at one of
    `DISCRETISATIONS` (the base's strips and timestep, or twice the strips, or half the step)."""
    base = load_scenario(case.base)
    overrides: dict[str, Any] = {"name": "noslip-" + case.name, "contact.creep": case.creep,
                                 "contact.start": case.start,
                                 "controller.kind": case.controller}  # fmt: skip
    if case.k_n is not None:
        overrides["contact.creep_coefficient_along_n"] = case.k_n
        overrides["contact.creep_coefficient_across_n"] = case.k_n
    if case.creep == "solver":  # MuJoCo's own friction as it was tuned: discrete, impratio 100
        overrides["simulation.integrator"] = "discrete"
    if case.family == "open loop":
        overrides.update({"initial.x_m": 0.0, "initial.phi_deg": 0.0, "duration_s": OPEN_LOOP_S})
    overrides.update(case.overrides)
    if discretisation == "2n,h":
        overrides["sheet.n_strips"] = 2 * int(overrides.get("sheet.n_strips",
                                                            base.sheet.n_strips))  # fmt: skip
    elif discretisation == "n,h/2":
        overrides["simulation.timestep_s"] = base.simulation.timestep_s / 2.0
    elif discretisation != "n,h":
        raise ValueError(f"unknown discretisation {discretisation!r}")
    text = with_overrides(base.source_text, overrides)
    return parse_scenario(text, origin=f"study case {case.name!r} ({discretisation})")


def medium(grammage_g_m2: float, nip_force_n: float) -> dict[str, Any]:
    """A medium of the media family on the `printer` scenario: its sheet (thickness in
    proportion to grammage), the nip force, and the buckle `operating_point` chooses for it;
    with whether it is feasible and why not. Its strips are the printer's, fewer where the
    stiffer sheet's zig-zag mode would turn past `ZIGZAG_STEP_LIMIT` a step."""
    from twin.core.contact_theory import (
        TYPICAL_ROLLER,
        bending_rigidity_n_m,
        operating_point,
        ruck,
        sheet_weight_n_m2,
    )

    printer = load_scenario("printer")
    sh = printer.sheet
    thickness = sh.thickness_m * grammage_g_m2 / 80.0
    rigidity = bending_rigidity_n_m(sh.youngs_modulus_pa, thickness, sh.poisson_ratio)
    weight = sheet_weight_n_m2(grammage_g_m2)
    point = operating_point(TYPICAL_ROLLER, rigidity, weight, sh.length_m,
                            printer.contact.wheel_friction, nip_force_n)  # fmt: skip
    buckle = math.ceil(point.buckle_m * 1e6) * 1e-6
    at_point = ruck(buckle, rigidity, weight, sh.length_m)
    at_paper = ruck(5e-6, rigidity, weight, sh.length_m)
    span = 2.0 * printer.mechanism.nip_half_span_m
    cone = printer.contact.wheel_friction * nip_force_n
    reason = None
    if at_point.length_m > RUCK_SPAN_FRACTION * span:
        reason = (f"its ruck at {buckle * 1e6:.0f} um is {at_point.length_m * 1e3:.0f} mm long, "
                  f"more than {RUCK_SPAN_FRACTION:.0%} of the {span * 1e3:.0f} mm between the "
                  f"nips")  # fmt: skip
    strips = sh.n_strips
    probe = msgspec.structs.replace(sh, thickness_m=thickness, grammage_g_m2=grammage_g_m2)
    turn = probe.zigzag_rate_rad_s() * printer.simulation.timestep_s
    if turn > ZIGZAG_STEP_LIMIT:
        strips = int(strips * math.sqrt(ZIGZAG_STEP_LIMIT / turn))
    return {
        "grammage_g_m2": grammage_g_m2,
        "nip_force_n": nip_force_n,
        "thickness_m": thickness,
        "buckle_m": buckle,
        "limited_by": point.limited_by,
        "push_n": point.push_n,
        "push_fraction": point.push_fraction,
        "ruck_length_m": at_point.length_m,
        "ruck_height_m": at_point.height_m,
        "paper_buckle_push_n": at_paper.push_n,
        "paper_buckle_push_fraction": at_paper.push_n / cone,
        "n_strips": strips,
        "feasible": reason is None,
        "infeasible_because": reason,
        "overrides": {
            "sheet.grammage_g_m2": grammage_g_m2, "sheet.thickness_m": thickness,
            "sheet.initial_buckle_m": buckle, "sheet.n_strips": strips,
            "reference.delta_m": buckle, "initial.delta_m": buckle,
            "contact.nip_force_n": nip_force_n,
        },
    }  # fmt: skip


def media(quick: bool) -> list[dict[str, Any]]:
    """Each grammage at the lowest nip force of `MEDIA_NIP_FORCES_N` at which it is feasible
    (or, infeasible at all of them, at the highest)."""
    out = []
    for g in GRAMMAGES_QUICK if quick else GRAMMAGES_FULL:
        options = [medium(g, n) for n in MEDIA_NIP_FORCES_N]
        out.append(next((m for m in options if m["feasible"]), options[-1]))
    return out


def cases(quick: bool) -> list[Case]:
    """The study's cases; `quick` keeps the ends of every sweep (CI runs it)."""
    out = [
        Case("traction-along-typical", "traction", "traction-along", "physical", None),
        Case("traction-across-typical", "traction", "traction-across", "physical", None),
        Case("traction-along-solver", "traction", "traction-along", "solver", None),
        Case("step-along-typical", "traction", "step-along", "physical", None),
        Case("step-across-typical", "traction", "step-across", "physical", None),
    ]
    if not quick:
        out.append(Case("traction-along-K300", "traction", "traction-along", "physical", 300.0))
        for k in (20.0, 1000.0):
            for speed in (0.25, 1.0):
                v = {"initial.speed_m_s": speed, "reference.speed_m_s": speed}
                for d in ("along", "across"):
                    out.append(Case(f"step-{d}-K{k:g}-V{speed:g}", "traction", f"step-{d}",
                                    "physical", k, v))  # fmt: skip
    for controller in CONTROLLERS:
        for label, overrides in rollers(quick).items():
            creep = "solver" if label == "solver" else "physical"
            out.append(Case(f"{controller}-{label}", "controllers", "closed-loop", creep, None,
                            {k: v for k, v in overrides.items() if k != "contact.creep"},
                            controller=controller, roller=label))  # fmt: skip
    for m in media(quick):
        label = f"media-{m['grammage_g_m2']:g}gsm-{m['nip_force_n']:g}N"
        if not m["feasible"]:  # refused: one row with its numbers, nothing run
            out.append(Case(label, "media", "infeasible", "physical", None, m["overrides"],
                            controller="none", base="printer", medium=m))  # fmt: skip
            continue
        for controller in CONTROLLERS:
            out.append(Case(f"{label}-{controller}", "media", "closed-loop", "physical", None,
                            m["overrides"], controller=controller, base="printer",
                            discretisations=("n,h", "n,h/2"), medium=m))  # fmt: skip
    open_ks = (47.0, 1000.0) if quick else (20.0, 47.0, 300.0, 1000.0)
    drag = {"contact.platen_drag_n": 0.5, "sheet.initial_buckle_m": 0.0}
    for speed in (0.5,) if quick else (0.25, 0.5, 1.0):
        v = {"initial.speed_m_s": speed, "reference.speed_m_s": speed, **drag}
        for k in open_ks:
            out.append(Case(f"straight-V{speed:g}-K{k:g}", "open loop", "straight", "physical",
                            k, v, start="unsteered"))  # fmt: skip
        out.append(Case(f"straight-V{speed:g}-solver", "open loop", "straight", "solver", None, v,
                        start="unsteered"))  # fmt: skip
    for angle in (0.05,) if quick else (0.01, 0.05, 0.2):
        ks: tuple[float | None, ...] = (*open_ks, None)
        for kk in ks:
            creep = "solver" if kk is None else "physical"
            label = "solver" if kk is None else f"K{kk:g}"
            out.append(Case(f"steer-{angle:g}rad-{label}", "open loop", "steer", creep, kk,
                            dict(drag), steer_rad=angle, start="unsteered"))  # fmt: skip
    for k in open_ks:
        out.append(Case(f"steer-rate-K{k:g}", "open loop", "steer-rate", "physical", k,
                        dict(drag), steer_rad=0.2, start="unsteered"))  # fmt: skip
    return out
