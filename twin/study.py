"""The no-slip study: where the paper's four nonholonomic constraints hold in the twin, by how
much the sheet departs from them, and how much of that is physics and how much the simulator.

Three families of cases, each a variation of the shipped `paper` scenario:

- **physics, open loop** (`MujocoPlant.hold`, 80 ms, sheet entering square and centred):
  straight feed, constant steer, toe-in, and a steering ramp at the paper's peak steering rate,
  against nip force, wheel-paper friction, sheet speed, platen drag and paper grammage;
- **physics, closed loop** (the paper's controller, 0.4 s): nip force x friction;
- **numerics** (straight feed and constant steer with generous friction): timestep,
  impratio, friction cone and solver, the simulator's own creep floor.

Per case: slip ratio along and across the wheel heading, creep (um/s, steady state), the
fraction of time sliding, the Pfaffian residual |A(p) pdot| on the measured state, the
divergence of x, y, phi, delta from the analytic kinematics driven by the measured wheels, and
for closed-loop cases the tracking errors. Beside it, the traction each nip supplies (the
measured tangential contact force) and the cone mu N: slip appears where the demand reaches
the cone. Every closed-loop case leaves its MCAP recording.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from twin.config import Scenario, load_scenario, parse_scenario, with_overrides
from twin.errors import SimulationError, TwinError

#: Tolerances of "the no-slip assumption holds" over a pass (the issue's suggestion).
DIVERGENCE_TOL_M = 10e-6
DIVERGENCE_TOL_RAD = 1e-4
OPEN_LOOP_S = 0.08
STEADY_AFTER_S = 0.04
#: The paper scenario's peak steering rate (analytic run: wheel 2, about 10 rad/s).
PEAK_STEER_RATE_RAD_S = 10.0


@dataclass(frozen=True)
class Case:
    name: str
    family: str  # "open loop", "closed loop", "numerics"
    manoeuvre: str  # "straight", "steer", "toe-in", "steer-rate", "closed-loop"
    varied: str  # the parameter varied ("base" for none)
    value: float | str
    overrides: dict[str, Any] = field(default_factory=dict)  # "section.key" -> value
    steer_rad: float = 0.05  # "steer": both wheels at this angle; "steer-rate": ramp to 0.2
    steer_rate_rad_s: float = PEAK_STEER_RATE_RAD_S  # "steer-rate": the ramp's rate


def scenario_for(case: Case) -> Scenario:
    """The paper scenario with the case's overrides (square and centred for open loop)."""
    # Not yet redone on the physical creep law (twin/nips.py): the study still measures
    # MuJoCo's own soft friction, the contact it was written for.
    overrides: dict[str, Any] = {
        "name": "noslip-" + case.name,
        "contact.creep": "solver",
        "simulation.integrator": "discrete",
    }
    if case.manoeuvre != "closed-loop":
        overrides.update({"initial.x_m": 0.0, "initial.phi_deg": 0.0, "duration_s": OPEN_LOOP_S})
    text = with_overrides(load_scenario("paper").source_text, {**overrides, **case.overrides})
    return parse_scenario(text, origin=f"study case {case.name!r}")


def cases(quick: bool) -> list[Case]:
    """The study's cases; `quick` keeps the ends of every sweep (under 2 minutes on 2 cores)."""
    out: list[Case] = []

    def sweep(
        family: str,
        manoeuvre: str,
        varied: str,
        key: str,
        values: Sequence[Any],
        extra: dict[str, Any] | None = None,
    ) -> None:
        for v in values:
            name = f"{manoeuvre}-{varied}-{v}"
            out.append(Case(name, family, manoeuvre, varied, v, {key: v, **(extra or {})}))

    pick = (lambda xs: [xs[0], xs[-1]]) if quick else (lambda xs: list(xs))
    forces = [0.25, 0.5, 1.0, 2.0, 5.0]
    frictions = [0.1, 0.3, 1.0]
    for manoeuvre in ("straight", "steer", "toe-in", "steer-rate"):
        out.append(Case(f"{manoeuvre}-base", "open loop", manoeuvre, "base", "-"))
    for angle in pick([0.01, 0.05, 0.1, 0.2]):
        out.append(
            Case(
                f"steer-steer_rad-{angle}",
                "open loop",
                "steer",
                "steer_rad",
                angle,
                steer_rad=angle,
            )
        )
    for rate in pick([2.0, 5.0, 10.0, 20.0]):
        out.append(
            Case(
                f"steer-rate-steer_rate_rad_s-{rate}",
                "open loop",
                "steer-rate",
                "steer_rate_rad_s",
                rate,
                steer_rate_rad_s=rate,
            )
        )
    sweep("open loop", "toe-in", "nip_force_n", "contact.nip_force_n", pick(forces))
    sweep("open loop", "steer-rate", "wheel_friction", "contact.wheel_friction", pick(frictions))
    sweep("open loop", "straight", "speed_m_s", "initial.speed_m_s", pick([0.25, 0.5, 1.0]))
    sweep(
        "open loop",
        "straight",
        "platen_drag_n",
        "contact.platen_drag_n",
        pick([0.0, 0.5, 2.0, 4.0]),
    )
    sweep("open loop", "steer", "grammage_g_m2", "sheet.grammage_g_m2", pick([60.0, 80.0, 160.0]))
    sweep(
        "open loop", "toe-in", "youngs_modulus_pa", "sheet.youngs_modulus_pa", pick([2e9, 4e9, 8e9])
    )
    for n in pick(forces) if quick else forces:
        for mu in [1.0] if quick else frictions:
            out.append(
                Case(
                    f"closed-loop-N{n}-mu{mu}",
                    "closed loop",
                    "closed-loop",
                    "nip force",
                    n,
                    {"contact.nip_force_n": n, "contact.wheel_friction": mu},
                )
            )
    generous = {"contact.nip_force_n": 5.0}
    for manoeuvre in ("straight", "steer"):
        sweep(
            "numerics",
            manoeuvre,
            "impratio",
            "simulation.impratio",
            pick([1.0, 10.0, 100.0]),
            generous,
        )
        for h in (5e-5, 1e-4):  # the contacts' time constant follows the step (2 h)
            name = f"{manoeuvre}-timestep_s-{h}"
            overrides = {
                **generous,
                "simulation.timestep_s": h,
                "contact.contact_timeconst_s": 2 * h,
            }
            out.append(Case(name, "numerics", manoeuvre, "timestep_s", h, overrides))
        if not quick:
            sweep(
                "numerics",
                manoeuvre,
                "cone",
                "simulation.cone",
                ["pyramidal", "elliptic"],
                generous,
            )
            sweep("numerics", manoeuvre, "solver", "simulation.solver", ["CG", "Newton"], generous)
    return out


# ---------------------------------------------------------------------------- one case
def _steer_targets(case: Case, t: float) -> tuple[float, float]:
    manoeuvre = case.manoeuvre
    if manoeuvre == "steer":
        return case.steer_rad, case.steer_rad
    if manoeuvre == "toe-in":
        return 0.01, -0.01
    if manoeuvre == "steer-rate":  # both wheels ramped at the paper's peak rate to 0.2 rad
        angle = min(case.steer_rate_rad_s * t, 0.2)
        return angle, angle
    return 0.0, 0.0


def _open_loop(scenario: Scenario, case: Case, mcap: Path) -> dict[str, np.ndarray]:
    """Hold a manoeuvre's wheel targets (u = 0) for the scenario's duration, recording it
    like any twin run (controller fields zero: there is none)."""
    from controllers.paper import Command
    from twin.loop import SideBySide, twin_row
    from twin.plant_mujoco import MujocoPlant
    from twin.record import McapRecorder

    plant = MujocoPlant(scenario)
    model = scenario.model(scenario.simulation.controller_convention)
    w = scenario.initial.speed_m_s / scenario.mechanism.wheel_radius_m
    period = scenario.simulation.control_period_s
    z4, z2 = np.zeros(4), np.zeros(2)
    idle = Command(u=z4, v=z4, steer_rate_unfiltered=z2, steer_rate_filtered=z2,
                   filter_rate=z2, surface=z2, reference=z4)  # fmt: skip
    rows: list[dict[str, Any]] = []
    with McapRecorder.for_scenario(mcap, scenario, "mujoco") as recorder:
        meas = plant.measure()
        side = SideBySide(model, meas, period)
        for _ in range(round(scenario.duration_s / period)):
            plant.hold(np.array([w, w]), np.array(_steer_targets(case, meas.time_s)))
            plant.step(np.zeros(4), period)
            meas = plant.measure()
            side.advance(meas, plant.period_mean)
            row = twin_row(meas, idle, side, model, z4, plant.sheet.section())
            recorder.write(row)
            rows.append(row)
        recorder.close({"completed": True, "manoeuvre": case.manoeuvre})
    return {
        "t": np.array([r["time_s"] for r in rows]), "p": np.array([r["p"] for r in rows]),
        "pdot": np.array([r["pdot"] for r in rows]),
        "along": np.array([r["slip_along_m_s"] for r in rows]),
        "across": np.array([r["slip_across_m_s"] for r in rows]),
        "ratio": np.array([r["slip_ratio"] for r in rows]),
        "sliding": np.array([r["sliding"] for r in rows]),
        "friction": np.array([r["friction_force_n"] for r in rows]),
        "normal": np.array([r["normal_force_n"] for r in rows]),
        "height": np.array([r["buckle_height_m"] for r in rows]),
        "analytic": np.array([r["analytic_p"] for r in rows]),
    }  # fmt: skip


def buckle_push_n(scenario: Scenario, delta_m: np.ndarray, height_m: np.ndarray) -> np.ndarray:
    """The compression a buckle of height h and excess length delta puts on the nips.

    A raised-cosine bump z = h/2 (1 - cos(2 pi s / l)) has excess length delta = (pi h)^2 /
    (4 l), so its length is l = (pi h)^2 / (4 delta); a plate strip of bending stiffness D L
    clamped over l carries the Euler load P = 4 pi^2 D L / l^2. (At the paper scenario's
    delta = 5 um, h = 0.39 mm: l = 75 mm, P = 1.09 N against 1.24 N measured.)
    """
    from twin.mjcf import bending_rigidity

    d = bending_rigidity(scenario) * scenario.sheet.length_m
    delta = np.maximum(delta_m, 1e-12)
    length = (np.pi * np.maximum(height_m, 0.0)) ** 2 / (4.0 * delta)
    with np.errstate(divide="ignore"):
        push = np.where(length > 1e-4, 4.0 * np.pi**2 * d / np.maximum(length, 1e-4) ** 2, 0.0)
    return np.asarray(np.where(delta_m > 1e-9, push, 0.0))


def traction_demand_n(scenario: Scenario, r: dict[str, np.ndarray]) -> np.ndarray:
    """(n,) the traction each nip must supply by the model: half the sheet's inertia force
    (its measured acceleration), half the platen drag, and the buckle's push."""
    sh = scenario.sheet
    mass = sh.grammage_g_m2 * 1e-3 * sh.width_m * sh.length_m
    vel = r["pdot"][:, :2]
    acc = np.gradient(vel, r["t"], axis=0) if len(r["t"]) > 2 else np.zeros_like(vel)
    inertia = 0.5 * mass * np.hypot(acc[:, 0], acc[:, 1])
    drag = 0.5 * scenario.contact.platen_drag_n
    return inertia + drag + buckle_push_n(scenario, r["p"][:, 3], r["height"])


def run_case(case: Case, out_dir: Path) -> dict[str, Any]:
    """Run one case; a case that fails becomes a row with its error, never a gap."""
    start = time.perf_counter()
    row: dict[str, Any] = {
        "name": case.name,
        "family": case.family,
        "manoeuvre": case.manoeuvre,
        "varied": case.varied,
        "value": case.value,
    }
    try:
        scenario = scenario_for(case)
        row["mu_n"] = scenario.contact.wheel_friction * scenario.contact.nip_force_n
        row["nip_force_n"] = scenario.contact.nip_force_n
        row["wheel_friction"] = scenario.contact.wheel_friction
        if case.manoeuvre == "closed-loop":
            row.update(_closed_loop(scenario, out_dir / "cases" / f"{case.name}.mcap"))
        else:
            mcap = out_dir / "cases" / f"{case.name}.mcap"
            row.update(_metrics(scenario, _open_loop(scenario, case, mcap)))
            row["recording"] = str(mcap)
        row["error"] = None
    except (TwinError, SimulationError) as exc:
        row["error"] = str(exc)
    row["wall_s"] = time.perf_counter() - start
    return row


def _metrics(scenario: Scenario, r: dict[str, np.ndarray]) -> dict[str, Any]:
    model = scenario.model(scenario.simulation.controller_convention)
    steady = r["t"] > STEADY_AFTER_S
    speed = np.hypot(r["along"], r["across"])
    demand = traction_demand_n(scenario, r)
    residual = np.abs(np.einsum("nij,nj->ni", model.constraints(r["p"]), r["pdot"]))
    div = np.abs(r["p"][:, :4] - r["analytic"]).max(axis=0)
    return {
        "slip_ratio_along_max": float(np.abs(r["along"]).max() / (scenario.initial.speed_m_s)),
        "slip_ratio_across_max": float(np.abs(r["across"]).max() / (scenario.initial.speed_m_s)),
        "slip_ratio_max": float(r["ratio"].max()),
        "creep_um_s": float(speed[steady].mean() * 1e6),
        "sliding_fraction": float(r["sliding"].mean()),
        "pfaffian_residual_max_m_s": float(residual.max()),
        "divergence": {
            "x_m": float(div[0]),
            "y_m": float(div[1]),
            "phi_rad": float(div[2]),
            "delta_m": float(div[3]),
        },
        # The traction a nip supplies: 99th percentile over the pass (contact spikes aside)
        # and the median once steady; the larger nip of the two.
        "traction_peak_n": float(np.percentile(r["friction"], 99, axis=0).max()),
        "traction_steady_n": float(np.median(r["friction"][steady], axis=0).max()),
        "demand_steady_n": float(np.median(demand[steady])),
        "demand_peak_n": float(np.percentile(demand, 99)),
        "holds": bool(
            div[0] < DIVERGENCE_TOL_M
            and div[1] < DIVERGENCE_TOL_M
            and div[2] < DIVERGENCE_TOL_RAD
            and div[3] < DIVERGENCE_TOL_M
        ),
    }


def _closed_loop(scenario: Scenario, mcap: Path) -> dict[str, Any]:
    from twin.loop import run_mujoco
    from twin.record import McapRecorder
    from twin.summary import summarise, summarise_twin

    with McapRecorder.for_scenario(mcap, scenario, "mujoco") as recorder:
        result = run_mujoco(scenario, sinks=[recorder])
        if result.twin is None:  # run_mujoco always measures the twin
            raise TwinError(f"case {scenario.name!r}: the run has no twin record")
        s = summarise(result.trajectory)
        twin = summarise_twin(result.trajectory, result.twin, scenario.contact.cone_n)
        recorder.close({**s, "completed": result.completed})
    tw, tr = result.twin, result.trajectory
    r = {
        "t": tr.time_s,
        "p": tr.p,
        "pdot": tr.pdot,
        "along": tw.slip_along_m_s,
        "across": tw.slip_across_m_s,
        "ratio": tw.slip_ratio,
        "sliding": tw.sliding,
        "friction": tw.friction_force_n,
        "analytic": tw.analytic_p,
        "height": tw.buckle_height_m,
    }
    out = _metrics(scenario, r)
    out["tracking_error"] = s["final_error"]
    out["completed"] = result.completed
    out["recording"] = str(mcap)
    out["sliding_fraction_per_nip"] = [
        twin["slip"][n]["sliding_fraction"] for n in ("nip1", "nip2")
    ]
    return out


# -------------------------------------------------------------------------- the study
def _work(args: tuple[Case, Path]) -> dict[str, Any]:
    return run_case(*args)


def noslip_study(
    out_dir: Path,
    quick: bool = False,
    workers: int = 2,
    progress: Callable[[int, int, str], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every case (in `workers` processes), write results.json, report.md, figures."""
    out_dir.mkdir(parents=True, exist_ok=True)
    todo = cases(quick)
    rows: list[dict[str, Any]] = []
    context = multiprocessing.get_context("spawn")  # numba and MuJoCo are not fork-safe
    with context.Pool(workers) as pool:
        for i, row in enumerate(pool.imap(_work, [(c, out_dir) for c in todo]), start=1):
            rows.append(row)
            if progress is not None:
                progress(i, len(todo), row["name"])
    (out_dir / "results.json").write_text(json.dumps(rows, indent=2) + "\n")
    write_report(rows, out_dir, quick)
    return rows


def print_progress(done: int, total: int, name: str) -> None:
    width = 30
    filled = round(width * done / total)
    sys.stderr.write(f"\r  [{'#' * filled}{'.' * (width - filled)}] {done}/{total} {name:<40}")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()


# ---------------------------------------------------------------------------- report
def _fmt(v: Any, scale: float = 1.0, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v * scale:.{digits}g}"


def write_report(rows: list[dict[str, Any]], out_dir: Path, quick: bool) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r.get("error") is None]
    lines = [
        "# The no-slip study",
        "",
        f"{len(rows)} cases{' (quick)' if quick else ''}, {len(rows) - len(ok)} failed. The "
        f"no-slip assumption *holds* in a case when the twin's x, y, delta stay within "
        f"{DIVERGENCE_TOL_M * 1e6:g} um and phi within {DIVERGENCE_TOL_RAD * 1e3:g} mrad of "
        "the analytic kinematics driven by the twin's own wheel states, over the whole pass.",
        "",
        "## Every case",
        "",
        "| case | mu N [N] | max slip ratio along / across | creep [um/s] | sliding "
        "| traction (p99) [N] | max A(p) pdot [mm/s] | div x / y [um] | div phi [mrad] "
        "| div delta [um] | holds |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if r.get("error"):
            lines.append(f"| {r['name']} | {_fmt(r.get('mu_n'))} | failed: {r['error']} ||||||||")
            continue
        d = r["divergence"]
        lines.append(
            f"| {r['name']} | {_fmt(r['mu_n'])} | {_fmt(r['slip_ratio_along_max'])} / "
            f"{_fmt(r['slip_ratio_across_max'])} | "
            f"{_fmt(r['creep_um_s'])} | {r['sliding_fraction']:.1%} | "
            f"{_fmt(r['traction_peak_n'])} | {_fmt(r['pfaffian_residual_max_m_s'], 1e3)} | "
            f"{_fmt(d['x_m'], 1e6)} / {_fmt(d['y_m'], 1e6)} | {_fmt(d['phi_rad'], 1e3)} | "
            f"{_fmt(d['delta_m'], 1e6)} | "
            f"{'yes' if r['holds'] else 'no'} |"
        )
    closed = [r for r in ok if r["manoeuvre"] == "closed-loop"]
    if closed:
        reference = max(closed, key=lambda r: r["mu_n"])
        lines += [
            "",
            "## The paper's scenario against the friction cone",
            "",
            "The traction each nip must supply by the model (`traction_demand_n`: half the "
            "sheet's inertia force, half the drag, and the Euler load of the buckle measured on "
            "the sheet) beside what it supplied and the cone mu N. The prediction: the no-slip "
            f"trajectory (the most generous case, mu N = {_fmt(reference['mu_n'])} N) needs "
            f"{_fmt(reference['demand_peak_n'])} N at its peak (99th percentile) and "
            f"{_fmt(reference['demand_steady_n'])} N steady, so a case is *predicted to slide* "
            "when its mu N is below that peak.",
            "",
            "| nip force [N] | mu | mu N [N] | demand, steady [N] | traction p99 / steady [N] "
            "| predicted to slide | sliding | x - x_d at 0.4 s [um] | delta - delta_d [um] |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for r in sorted(closed, key=lambda r: r["mu_n"]):
            e = r["tracking_error"]
            lines.append(
                f"| {r['nip_force_n']:g} | {r['wheel_friction']:g} | {_fmt(r['mu_n'])} | "
                f"{_fmt(r['demand_steady_n'])} | {_fmt(r['traction_peak_n'])} / "
                f"{_fmt(r['traction_steady_n'])} | "
                f"{'yes' if r['mu_n'] < reference['demand_peak_n'] else 'no'} | "
                f"{r['sliding_fraction']:.1%} | {_fmt(e['x_m'], 1e6)} | "
                f"{_fmt(e['delta_m'], 1e6)} |"
            )
    numerics = [r for r in ok if r["family"] == "numerics"]
    if numerics:
        lines += [
            "",
            "## The simulator's creep floor (generous friction, 5 N)",
            "",
            "| manoeuvre | setting | value | creep [um/s] | max slip ratio |",
            "|---|---|---|---|---|",
        ]
        for r in numerics:
            lines.append(
                f"| {r['manoeuvre']} | {r['varied']} | {r['value']} | "
                f"{_fmt(r['creep_um_s'])} | {_fmt(r['slip_ratio_max'])} |"
            )

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    lim = [0.02, 6.0]
    axes[1].plot(lim, lim, "k:", lw=0.8, label="the cone: traction = mu N")
    for manoeuvre, marker in (("closed-loop", "o"), ("toe-in", "s"), ("steer-rate", "^")):
        pts = sorted(
            (r["mu_n"], r["slip_ratio_max"], r["traction_steady_n"])
            for r in ok
            if r["manoeuvre"] == manoeuvre and r["family"] != "numerics"
        )
        if pts:
            mu_n, ratio, traction = zip(*pts, strict=True)
            axes[0].loglog(mu_n, np.maximum(ratio, 1e-9), marker + "-", label=manoeuvre)
            axes[1].loglog(mu_n, np.maximum(traction, 1e-3), marker + "-", label=manoeuvre)
    for ax in axes:
        ax.set_xlabel("friction cone mu N [N]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    axes[0].set_ylabel("max slip ratio over the pass")
    axes[1].set_ylabel("traction supplied once steady (median) [N]")
    fig.suptitle("Where the no-slip assumption breaks: slip against the friction cone")
    fig.tight_layout()
    fig.savefig(out_dir / "slip_vs_cone.png", dpi=110)
    plt.close(fig)
    lines += ["", "![slip against the friction cone](slip_vs_cone.png)", ""]
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path
