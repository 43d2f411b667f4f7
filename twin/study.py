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
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from twin.config import Scenario, load_scenario, parse_scenario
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


def _dump_toml(data: dict[str, Any]) -> str:
    lines: list[tuple[str, Any]] = []
    tables: list[tuple[str, Any]] = []
    for key, value in data.items():
        (tables if isinstance(value, dict) else lines).append((key, value))
    out = [f"{k} = {json.dumps(v)}" for k, v in lines]
    for name, table in tables:
        out.append(f"[{name}]")
        out += [f"{k} = {json.dumps(v)}" for k, v in table.items()]
    return "\n".join(out) + "\n"


def scenario_for(case: Case) -> Scenario:
    """The paper scenario with the case's overrides (square and centred for open loop)."""
    data = tomllib.loads(load_scenario("paper").source_text)
    data["name"] = "noslip-" + case.name
    if case.manoeuvre != "closed-loop":
        data["initial"]["x_m"] = 0.0
        data["initial"]["phi_deg"] = 0.0
        data["duration_s"] = OPEN_LOOP_S
    for key, value in case.overrides.items():
        section, name = key.split(".")
        data.setdefault(section, {})[name] = value
    return parse_scenario(_dump_toml(data), origin=f"study case {case.name!r}")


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
def _steer_targets(manoeuvre: str, t: float) -> tuple[float, float]:
    if manoeuvre == "steer":
        return 0.05, 0.05
    if manoeuvre == "toe-in":
        return 0.01, -0.01
    if manoeuvre == "steer-rate":  # both wheels ramped at the paper's peak rate to 0.2 rad
        angle = min(PEAK_STEER_RATE_RAD_S * t, 0.2)
        return angle, angle
    return 0.0, 0.0


def _open_loop(scenario: Scenario, manoeuvre: str) -> dict[str, np.ndarray]:
    from twin.loop import _kinematics_step  # the analytic side-by-side of the twin's loop
    from twin.plant_mujoco import MujocoPlant

    plant = MujocoPlant(scenario)
    model = scenario.model(scenario.simulation.controller_convention)
    w = scenario.initial.speed_m_s / scenario.mechanism.wheel_radius_m
    period = scenario.simulation.control_period_s
    rows: dict[str, list[Any]] = {
        k: []
        for k in (
            "t",
            "p",
            "pdot",
            "along",
            "across",
            "ratio",
            "sliding",
            "friction",
            "normal",
            "analytic",
        )
    }
    meas = plant.measure()
    analytic = meas.p.copy()
    for _ in range(round(scenario.duration_s / period)):
        plant.hold(np.array([w, w]), np.array(_steer_targets(manoeuvre, meas.time_s)))
        plant.step(np.zeros(4), period)
        analytic = _kinematics_step(model, analytic, meas.pdot[4:], period)
        meas = plant.measure()
        nips = meas.nips
        for key, value in (
            ("t", meas.time_s),
            ("p", meas.p),
            ("pdot", meas.pdot),
            ("along", nips.slip_along_m_s),
            ("across", nips.slip_across_m_s),
            ("ratio", nips.slip_ratio),
            ("sliding", nips.sliding),
            ("friction", nips.friction_force_n),
            ("normal", nips.normal_force_n),
            ("analytic", analytic[:4].copy()),
        ):
            rows[key].append(value)
    return {k: np.array(v) for k, v in rows.items()}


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
        if case.manoeuvre == "closed-loop":
            row.update(_closed_loop(scenario, out_dir / "cases" / f"{case.name}.mcap"))
        else:
            row.update(_metrics(scenario, _open_loop(scenario, case.manoeuvre)))
        row["error"] = None
    except (TwinError, SimulationError) as exc:
        row["error"] = str(exc)
    row["wall_s"] = time.perf_counter() - start
    return row


def _metrics(scenario: Scenario, r: dict[str, np.ndarray]) -> dict[str, Any]:
    model = scenario.model(scenario.simulation.controller_convention)
    steady = r["t"] > STEADY_AFTER_S
    speed = np.hypot(r["along"], r["across"])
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

    with McapRecorder(
        mcap,
        scenario_text=scenario.source_text,
        plant="mujoco",
        sheet=scenario.sheet.kind.value,
        nip_half_span_m=scenario.mechanism.nip_half_span_m,
        wheel_radius_m=scenario.mechanism.wheel_radius_m,
    ) as recorder:
        result = run_mujoco(scenario, sinks=[recorder])
        if result.twin is None:  # run_mujoco always measures the twin
            raise TwinError(f"case {scenario.name!r}: the run has no twin record")
        s = summarise(result.trajectory)
        twin = summarise_twin(result.trajectory, result.twin)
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
        "| case | mu N [N] | max slip ratio | creep [um/s] | sliding | traction (p99) [N] "
        "| div x [um] | div phi [mrad] | div delta [um] | holds |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if r.get("error"):
            lines.append(f"| {r['name']} | {_fmt(r.get('mu_n'))} | failed: {r['error']} |||||||")
            continue
        d = r["divergence"]
        lines.append(
            f"| {r['name']} | {_fmt(r['mu_n'])} | {_fmt(r['slip_ratio_max'])} | "
            f"{_fmt(r['creep_um_s'])} | {r['sliding_fraction']:.1%} | "
            f"{_fmt(r['traction_peak_n'])} | "
            f"{_fmt(d['x_m'], 1e6)} | {_fmt(d['phi_rad'], 1e3)} | {_fmt(d['delta_m'], 1e6)} | "
            f"{'yes' if r['holds'] else 'no'} |"
        )
    closed = [r for r in ok if r["manoeuvre"] == "closed-loop"]
    if closed:
        lines += [
            "",
            "## The paper's scenario against the friction cone",
            "",
            "| mu N [N] | traction p99 / steady [N] | sliding | x - x_d at 0.4 s [um] "
            "| delta - delta_d [um] |",
            "|---|---|---|---|---|",
        ]
        for r in sorted(closed, key=lambda r: r["mu_n"]):
            e = r["tracking_error"]
            lines.append(
                f"| {_fmt(r['mu_n'])} | {_fmt(r['traction_peak_n'])} / "
                f"{_fmt(r['traction_steady_n'])} | "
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
