"""The no-slip study: where the paper's no-slip assumption holds for a real rubber roller,
measured on the twin's physical creep law (`twin.nips`), and how far MuJoCo's own soft
friction is from one.

Families of cases, each a variation of the shipped `paper` scenario:

- **traction**: the traction-curve rig (`twin.traction`) of the typical roller along and
  across the heading, of a stiff roller, and of MuJoCo's own friction;
- **closed loop**: the paper's controller on the paper scenario, over the nips' creep
  coefficient K (20-10000 N, a rubber roller is 20-200 N) and the cone mu N;
- **open loop** (`MujocoPlant.hold`, 80 ms, sheet square and centred): straight feed against
  a platen drag at three speeds, constant steer and a steering ramp at the paper's peak rate,
  over K;
- **comparison**: the same on MuJoCo's own friction (`contact.creep = "solver"`);
- **controllers**: the paper's controller and the creep-robust one (`controllers.creep_robust`,
  scenario `paper-creep-robust`) on the paper scenario from the rolling equilibrium, over
  K = 50-1000 N (and the typical roller in the full study).

Every run case runs at the scenario's timestep h and at h / 2 (control period and contact time
constant halved with it). The twin's integrator is first order, so its divergence from the
continuous kinematics carries an O(h) part of its own (the reconstruction residual halves with
the step): the verdict uses the divergence extrapolated to h -> 0, 2 D(h/2) - D(h), and the
case is *converged* when the h / 2 run already gives that verdict. The no-slip assumption
*holds* in a case when x, y and delta stay within 10 um and phi within 0.1 mrad of the paper's
no-slip kinematics driven by the twin's own wheels over the whole pass; for closed loop the
paper's targets are reported too.
Every closed-loop case leaves its MCAP recording.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from twin.config import Scenario, load_scenario, parse_scenario, with_overrides
from twin.errors import SimulationError, TwinError
from twin.schema import json_text, to_builtins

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


# ---------------------------------------------------------------------------- one case
def _open_loop(scenario: Scenario, case: Case) -> dict[str, Any]:
    """The manoeuvre (`controllers.manoeuvre`) on the twin through the one loop; the twin
    against the no-slip kinematics driven by its own wheels (`twin.side_by_side`)."""
    from controllers.manoeuvre import Manoeuvre
    from twin.loop import run_loop
    from twin.plant_mujoco import MujocoPlant

    controller = Manoeuvre(
        scenario.model(scenario.simulation.controller_convention),
        scenario.reference.trajectory(),
        manoeuvre=case.manoeuvre,
        steer_rad=case.steer_rad,
        steer_rate_rad_s=case.steer_rate_rad_s,
    )
    result = run_loop(scenario, MujocoPlant(scenario), controller)
    if result.error is not None:
        raise result.error
    twin = result.twin
    if twin is None:  # the MuJoCo plant always measures the twin
        raise TwinError(f"case {scenario.name!r}: the run has no twin record")
    div = np.abs(result.trajectory.p[:, :4] - twin.analytic_p).max(axis=0)
    slip, sliding, traction = twin.slip_ratio, twin.sliding, twin.friction_force_n
    return {
        "divergence": _xyzd(div),
        "creepage_max": float(np.max(slip)),
        "sliding_fraction": float(np.mean(sliding)),
        "traction_max_n": float(np.max(traction)),
        "holds": _holds(div),
    }


def _closed_loop(scenario: Scenario, mcap: Path | None) -> dict[str, Any]:
    from twin.loop import run_mujoco
    from twin.recording import McapRecorder
    from twin.report import run_summary

    if mcap is None:
        result = run_mujoco(scenario)
    else:
        with McapRecorder.for_scenario(mcap, scenario, "mujoco") as recorder:
            result = run_mujoco(scenario, sinks=[recorder])
            recorder.close(run_summary(result))
    s = run_summary(result)
    if s.slip is None or s.model_divergence is None or s.traction_at_start is None:
        raise TwinError(f"case {scenario.name!r}: the run has no twin record")
    e, div = s.final_error, s.model_divergence
    return {
        "final_error": to_builtins(e),
        "divergence": to_builtins(div),
        "reconstruction_residual": to_builtins(s.slip_reconstruction_residual),
        "sliding_fraction": float(np.mean([nip.sliding_fraction for nip in s.slip.values()])),
        "traction_at_start": s.traction_at_start.fraction_of_cone,
        "buckle_min_m": s.buckle.min_m,
        "creep_law": s.creep,
        "meets_targets": bool(
            abs(e.x_m) <= TARGET_X_M
            and abs(e.phi_rad) <= TARGET_PHI_RAD
            and abs(e.delta_m) <= TARGET_DELTA_M
            and s.buckle.min_m > -1e-6
            and result.completed
        ),
        "holds": _holds(np.array([div.x_m, div.y_m, div.phi_rad, div.delta_m])),
        "completed": result.completed,
    }


def _traction(scenario: Scenario, case: Case) -> dict[str, Any]:
    from twin.traction import traction_curve

    direction = case.manoeuvre.removeprefix("traction-")
    points = traction_curve(scenario, direction)
    along, across = scenario.contact.creep_coefficients_n()
    k = along if direction == "along" else across
    linear = [p for p in points if not p.sliding]
    law = [abs(p.creepage * k / p.force_n - 1.0) for p in linear if p.force_n > 0]
    equivalent = [p.force_n * 1.0 / p.creepage for p in linear if p.creepage > 0]
    return {
        "points": [
            {"force_n": p.force_n, "creepage": p.creepage, "sliding": p.sliding, "load_n": p.load_n}
            for p in points
        ],
        "creep_coefficient_n": k if case.creep == "physical" else None,
        "law_error_max": max(law) if case.creep == "physical" and law else None,
        "equivalent_k_n": float(np.median(equivalent)) if equivalent else None,
        "mu_n": scenario.contact.cone_n,
    }


def _xyzd(v: np.ndarray) -> dict[str, float]:
    return {"x_m": float(v[0]), "y_m": float(v[1]), "phi_rad": float(v[2]), "delta_m": float(v[3])}


def _holds(div: np.ndarray) -> bool:
    return bool(
        div[0] < DIVERGENCE_TOL_M
        and div[1] < DIVERGENCE_TOL_M
        and div[2] < DIVERGENCE_TOL_RAD
        and div[3] < DIVERGENCE_TOL_M
    )


def _extrapolated(coarse: dict[str, float], fine: dict[str, float]) -> dict[str, float]:
    """Divergence at h -> 0 from h and h / 2: the twin's integrator is first order (its
    reconstruction residual halves with the step, tested), so D_0 = 2 D_(h/2) - D_h."""
    return {q: max(0.0, 2.0 * fine[q] - coarse[q]) for q in coarse}


def _verdict(runs: list[dict[str, Any]], family: str) -> dict[str, Any]:
    """holds: on the divergence extrapolated to h -> 0; converged: the h / 2 run gives the
    same verdicts (and, closed loop, the targets met or missed alike)."""
    coarse, fine = runs
    zero = _extrapolated(coarse["divergence"], fine["divergence"])
    holds = _holds(np.array([zero["x_m"], zero["y_m"], zero["phi_rad"], zero["delta_m"]]))
    converged = fine["holds"] == holds and coarse.get("meets_targets") == fine.get("meets_targets")
    return {"divergence_h0": zero, "holds": holds, "converged": converged}


def run_case(case: Case, out_dir: Path) -> dict[str, Any]:
    """Run one case at h and h / 2; a case that fails becomes a row with its error."""
    start = time.perf_counter()
    row: dict[str, Any] = {
        "name": case.name,
        "family": case.family,
        "manoeuvre": case.manoeuvre,
        "creep": case.creep,
        "k_n": case.k_n,
        "mu_n": case.mu_n,
        "steer_rad": case.steer_rad,
        "start": case.start,
        "controller": case.controller,
    }
    try:
        if case.family == "traction":
            scenario = scenario_for(case)
            row["k_n"] = (
                scenario.contact.creep_coefficients_n()[0] if case.creep == "physical" else None
            )
            row.update(_traction(scenario, case))
        else:
            runs = []
            for h in (1e-4, 5e-5):
                scenario = scenario_for(case, h)
                if case.manoeuvre == "closed-loop":
                    mcap = out_dir / "cases" / f"{case.name}.mcap" if h == 1e-4 else None
                    runs.append(_closed_loop(scenario, mcap))
                else:
                    runs.append(_open_loop(scenario, case))
            row.update(runs[0])
            row["half_step"] = runs[1]
            row.update(_verdict(runs, case.family))
            if case.manoeuvre == "closed-loop":
                row["recording"] = str(out_dir / "cases" / f"{case.name}.mcap")
        row["error"] = None
    except (TwinError, SimulationError) as exc:
        row["error"] = str(exc)
    row["wall_s"] = time.perf_counter() - start
    return row


# -------------------------------------------------------------------------- the study
def _work(args: tuple[Case, Path]) -> dict[str, Any]:
    return run_case(*args)


def case_key(case: Case) -> str:
    """What a case's result depends on: the case and the scenario text it runs (so that a
    changed base scenario is not resumed from an old journal)."""
    text = repr(case) + scenario_for(case).source_text
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def noslip_study(
    out_dir: Path,
    quick: bool = False,
    workers: int = 2,
    progress: Callable[[int, int, str], None] | None = None,
    families: list[str] | None = None,
    ray_address: str | None = None,
) -> list[dict[str, Any]]:
    """Run every case, or those of `families`, through the sweep engine's pool
    (`twin.sweep.map_tasks`: local processes or Ray); write results.json, report.md and the
    figures. Resumable: each finished case is journalled (`cases.jsonl`) and a rerun into
    the same directory runs only the cases the journal lacks."""
    from twin.sweep import map_tasks

    out_dir.mkdir(parents=True, exist_ok=True)
    wanted = [c for c in cases(quick) if families is None or c.family in families]
    journal = out_dir / "cases.jsonl"
    done: dict[str, dict[str, Any]] = {}
    if journal.exists():
        for line in journal.read_text().splitlines():
            if line.strip():
                row = json.loads(line)
                done[row["name"]] = row
    keys = {c.name: case_key(c) for c in wanted}
    # A journalled row counts only for the same case on the same scenario (its key).
    done = {name: row for name, row in done.items() if row.get("key") == keys.get(name)}
    todo = [c for c in wanted if c.name not in done]
    with journal.open("a") as f:
        results = map_tasks(_work, [(c, out_dir) for c in todo], workers, ray_address)
        for i, row in enumerate(results, start=1):
            row["key"] = keys[row["name"]]
            f.write(json_text(row, indent=None) + "\n")
            f.flush()
            done[row["name"]] = row
            if progress is not None:
                progress(i, len(todo), row["name"])
    rows = [done[c.name] for c in wanted]  # in the catalogue's order, however they finished
    (out_dir / "results.json").write_text(json_text(rows) + "\n")
    write_report(rows, out_dir, quick)
    return rows


def _noslip_headline(rows: list[dict[str, Any]]) -> str:
    failed = sum(1 for r in rows if r.get("error"))
    holds = sum(1 for r in rows if r.get("holds"))
    return (
        f"the no-slip assumption holds in {holds}, fails in {len(rows) - holds - failed}, "
        f"{failed} runs failed"
    )


@dataclass(frozen=True)
class Study:
    """A registered study: `twin study NAME` runs it (the CLI builds its commands from
    `STUDIES`, so a new study is a new entry here, not a change to the CLI)."""

    help: str
    families: tuple[str, ...]
    run: Callable[..., list[dict[str, Any]]]  # (out_dir, quick, workers, progress, families)
    headline: Callable[[list[dict[str, Any]]], str]


STUDIES: dict[str, Study] = {
    "noslip": Study(
        help="where the no-slip assumption holds, and which controller copes",
        families=FAMILIES,
        run=noslip_study,
        headline=_noslip_headline,
    ),
}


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


def _yes(flag: Any) -> str:
    return "yes" if flag else "no"


def _threshold(closed: list[dict[str, Any]], mu_n: float,
               start: str = "unsteered") -> tuple[float | None, float | None]:  # fmt: skip
    """(largest K that fails, smallest K that meets the targets) for one mu N and start."""
    pts = sorted(
        (r["k_n"], r["meets_targets"])
        for r in closed
        if r["creep"] == "physical" and r["mu_n"] == mu_n and r.get("start", "unsteered") == start
    )
    fails = [k for k, ok in pts if not ok]
    meets = [k for k, ok in pts if ok and (not fails or k > max(fails))]
    return (max(fails) if fails else None, min(meets) if meets else None)


def _k_order(row: dict[str, Any]) -> float:
    return math.inf if row["k_n"] is None else float(row["k_n"])


def _k_label(row: dict[str, Any]) -> str:
    return "typical" if row["k_n"] is None else f"{row['k_n']:g}"


def _controllers_figure(compared: list[dict[str, Any]], out_dir: Path, plt: Any) -> None:
    """|x|, |phi|, |delta| errors at 0.4 s against K, one line per controller."""
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.0))
    panels = (("x_m", 1e6, TARGET_X_M, "|x - x_d| [um]"),
              ("phi_rad", 1e3, TARGET_PHI_RAD, "|phi - phi_d| [mrad]"),
              ("delta_m", 1e6, TARGET_DELTA_M, "|delta - delta_d| [um]"))  # fmt: skip
    for i, name in enumerate(sorted({r["controller"] for r in compared})):
        runs = sorted(
            (r for r in compared if r["controller"] == name and r["k_n"] is not None),
            key=_k_order,
        )
        k = np.array([r["k_n"] for r in runs])
        for ax, (key, scale, _, _) in zip(axes, panels, strict=True):
            err = np.array([abs(r["final_error"][key]) * scale for r in runs])
            ax.loglog(k, np.maximum(err, 1e-4), "o-", color=f"C{i}", label=name)
            missed = np.array([not r["meets_targets"] for r in runs], dtype=bool)
            ax.loglog(k[missed], np.maximum(err[missed], 1e-4), "x", color="C3", ms=10)
    for ax, (_, scale, target, label) in zip(axes, panels, strict=True):
        ax.axhline(target * scale, color="k", ls=":", lw=0.8, label="target")
        ax.set_xlabel("creep coefficient K per nip [N]")
        ax.set_ylabel(label + " at 0.4 s (floor 1e-4)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.suptitle(
        "The paper's controller and the creep-robust one on creeping nips (x: targets missed)"
    )
    fig.tight_layout()
    fig.savefig(out_dir / "controllers_vs_k.png", dpi=110)
    plt.close(fig)


def write_report(rows: list[dict[str, Any]], out_dir: Path, quick: bool) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r.get("error") is None]
    traction = [r for r in ok if r["family"] == "traction"]
    closed = [r for r in ok if r["family"] == "closed loop"]
    opened = [r for r in ok if r["family"] == "open loop"]
    compared = [r for r in ok if r["family"] == "controllers"]
    lines = [
        "# The no-slip study",
        "",
        f"{len(rows)} cases{' (quick)' if quick else ''}, {len(rows) - len(ok)} failed. Each "
        "nip follows the stated creep law F = K x creepage up to mu N (`contact.creep = "
        '"physical"`); a rubber-covered roller of these sizes has K = 20-200 N (the typical '
        "roller: 47 N along, 36 N across at 2 N). Every run case ran at h = 1e-4 s and "
        "5e-5 s; the twin's integrator is first order, so divergences are extrapolated to "
        "h -> 0 (2 D(h/2) - D(h)) and a case is *converged* when the h/2 run already gives "
        "the same verdict. The no-slip assumption *holds* when x, y, "
        f"delta stay within {DIVERGENCE_TOL_M * 1e6:g} um and phi within "
        f"{DIVERGENCE_TOL_RAD * 1e3:g} mrad of the paper's no-slip kinematics driven by the "
        "twin's own wheels over the whole pass.",
        "",
    ]
    failed = [r for r in rows if r.get("error")]
    for r in failed:
        lines.append(f"- {r['name']}: failed: {r['error']}")
    verdict = []
    for n in sorted({r["mu_n"] for r in closed}):
        worst, best = _threshold(closed, n)
        verdict.append(
            f"- **mu N = {n:g} N**: the paper's controller meets its targets only from "
            f"K = {_fmt(best)} N (fails up to {_fmt(worst)} N); on MuJoCo's own friction: "
            + _yes(
                next(
                    (
                        r["meets_targets"]
                        for r in closed
                        if r["creep"] == "solver" and r["mu_n"] == n
                    ),
                    None,
                )
            )
        )
    toed = sorted({r["mu_n"] for r in closed if r.get("start") == "rolling-equilibrium"})
    for n in toed:
        worst, best = _threshold(closed, n, "rolling-equilibrium")
        verdict.append(
            f"- **mu N = {n:g} N, wheels toed in at t = 0** (`contact.start = "
            f'"rolling-equilibrium"`): meets its targets from K = {_fmt(best)} N (fails up '
            f"to {_fmt(worst)} N)"
        )
    for name in sorted({r["controller"] for r in compared}):
        runs = sorted((r for r in compared if r["controller"] == name), key=_k_order)
        met = [_k_label(r) for r in runs if r["meets_targets"]]
        missed = [_k_label(r) for r in runs if not r["meets_targets"]]
        verdict.append(
            f"- **controller {name!r}** (from the rolling equilibrium, mu N = 2 N): meets the "
            f"targets at K = {', '.join(met) or 'none'}; misses them at "
            f"K = {', '.join(missed) or 'none'}"
        )
    lines += ["## The verdict", "", *verdict, ""]
    if traction:
        lines += [
            "## Traction curves (the rig)",
            "",
            "| case | K [N] | max deviation from the law (sticking) | K equivalent "
            "[N] | slides at a load of [N] |",
            "|---|---|---|---|---|",
        ]
        for r in traction:
            slide = next((p["load_n"] for p in r["points"] if p["sliding"]), None)
            lines.append(
                f"| {r['name']} | {_fmt(r['creep_coefficient_n'])} | "
                f"{_fmt(r['law_error_max'], 100)} % | {_fmt(r['equivalent_k_n'])} | "
                f"{_fmt(slide)} |"
            )
        lines += ["", "![traction curves](traction_curves.png)", ""]
    if closed:
        lines += [
            "## The paper's scenario, closed loop",
            "",
            "| case | K [N] | mu N [N] | x - x_d [um] | delta - delta_d [um] | sliding "
            "| traction at t=0 / mu N | max divergence (h -> 0) x / delta [um] | targets | holds "
            "| converged |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in sorted(closed, key=lambda r: (r["mu_n"], r["k_n"] or math.inf)):
            e, d = r["final_error"], r["divergence_h0"]
            lines.append(
                f"| {r['name']} | {_fmt(r['k_n'])} | {r['mu_n']:g} | {_fmt(e['x_m'], 1e6)} | "
                f"{_fmt(e['delta_m'], 1e6)} | {r['sliding_fraction']:.1%} | "
                f"{_fmt(r['traction_at_start'])} | {_fmt(d['x_m'], 1e6)} / "
                f"{_fmt(d['delta_m'], 1e6)} | {_yes(r['meets_targets'])} | {_yes(r['holds'])} "
                f"| {_yes(r['converged'])} |"
            )
        lines += [
            "",
            "![divergence against K](divergence_vs_k.png)",
            "",
            "![hold/fail map](hold_map.png)",
            "",
        ]
    if compared:
        lines += [
            "## Controllers on creeping nips",
            "",
            "The paper scenario from the rolling equilibrium (wheels toed in at t = 0), "
            "mu N = 2 N, K the same along and across (typical: the typical roller's 47 / 36 N). "
            "Targets at 0.4 s: |x - x_d| <= 20 um, |phi - phi_d| <= 0.1 mrad, "
            "|delta - delta_d| <= 1 um, never stretched.",
            "",
            "| controller | K [N] | x - x_d [um] | phi - phi_d [mrad] | delta - delta_d [um] "
            "| min delta [um] | sliding | targets | converged |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for r in sorted(compared, key=lambda r: (r["controller"], _k_order(r))):
            e = r["final_error"]
            lines.append(
                f"| {r['controller']} | {_k_label(r)} | {_fmt(e['x_m'], 1e6)} | "
                f"{_fmt(e['phi_rad'], 1e3)} | {_fmt(e['delta_m'], 1e6)} | "
                f"{_fmt(r['buckle_min_m'], 1e6)} | {r['sliding_fraction']:.1%} | "
                f"{_yes(r['meets_targets'])} | {_yes(r['converged'])} |"
            )
        lines += ["", "![the controllers against K](controllers_vs_k.png)", ""]
    if opened:
        lines += [
            "## Open loop (80 ms, square and centred, 0.5 N platen drag)",
            "",
            "| case | K [N] | max creepage | sliding | max divergence (h -> 0) x / y / delta [um]"
            " | phi [mrad] | holds | converged |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in opened:
            d = r["divergence_h0"]
            lines.append(
                f"| {r['name']} | {_fmt(r['k_n'])} | {_fmt(r['creepage_max'])} | "
                f"{r['sliding_fraction']:.1%} | {_fmt(d['x_m'], 1e6)} / {_fmt(d['y_m'], 1e6)} / "
                f"{_fmt(d['delta_m'], 1e6)} | {_fmt(d['phi_rad'], 1e3)} | {_yes(r['holds'])} | "
                f"{_yes(r['converged'])} |"
            )
    _figures(traction, closed, out_dir, plt)
    if compared:
        _controllers_figure(compared, out_dir, plt)
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _figures(
    traction: list[dict[str, Any]], closed: list[dict[str, Any]], out_dir: Path, plt: Any
) -> None:
    if traction:
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        for i, r in enumerate(traction):
            stick = [p for p in r["points"] if not p["sliding"] and p["creepage"] is not None]
            slid = [p for p in r["points"] if p["sliding"] and p["creepage"] is not None]
            xi = np.array([p["creepage"] for p in stick])
            f = np.array([p["force_n"] for p in stick])
            ax.semilogx(np.maximum(xi, 1e-7) * 100, f, "o-", ms=4, color=f"C{i}", label=r["name"])
            # Past the cone a sliding nip hops (soft cone): drawn at the cone, not its force.
            for p in slid:
                ax.semilogx(max(p["creepage"], 1e-7) * 100, r["mu_n"], "x", ms=8, color=f"C{i}")
        mu_n = traction[0]["mu_n"]
        ax.axhline(mu_n, color="k", ls=":", lw=0.8, label="the cone mu N (x: sliding)")
        ax.set_xlabel("creepage [%]")
        ax.set_ylabel("tangential force per nip [N]")
        ax.set_title("Traction curves: the creep law against MuJoCo's own friction", fontsize=9)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out_dir / "traction_curves.png", dpi=110)
        plt.close(fig)

    physical = [r for r in closed if r["creep"] == "physical"]
    if not physical:
        return
    groups = sorted({(r["mu_n"], r.get("start", "unsteered")) for r in physical})
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for n, start in groups:
        members = [r for r in physical if (r["mu_n"], r.get("start", "unsteered")) == (n, start)]
        pts = sorted(
            (r["k_n"], abs(r["final_error"]["x_m"]), abs(r["final_error"]["delta_m"]))
            for r in members
        )
        k, ex, ed = (np.array(v) for v in zip(*pts, strict=True))
        label = f"mu N = {n:g} N" + (", toed in" if start != "unsteered" else "")
        style = "s--" if start != "unsteered" else "o-"
        axes[0].loglog(k, np.maximum(ex, 1e-8) * 1e6, style, label=label)
        axes[1].semilogx(k, ed * 1e6, style, label=label)
    axes[0].axhline(TARGET_X_M * 1e6, color="k", ls=":", lw=0.8, label="target 20 um")
    axes[1].axhline(TARGET_DELTA_M * 1e6, color="k", ls=":", lw=0.8, label="target 1 um")
    for ax in axes:
        ax.axvspan(20, 200, color="C2", alpha=0.12, label="rubber rollers")
        ax.set_xlabel("creep coefficient K per nip [N]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    axes[0].set_ylabel("|x - x_d| at 0.4 s [um]")
    axes[1].set_ylabel("|delta - delta_d| at 0.4 s [um]")
    fig.suptitle("The paper's controller on creeping nips: its errors at 0.4 s against K")
    fig.tight_layout()
    fig.savefig(out_dir / "divergence_vs_k.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    rows = list(groups)
    for r in physical:
        colour = "C2" if r["meets_targets"] else "C3"
        marker = "o" if r["converged"] else "x"
        ax.semilogx(r["k_n"], rows.index((r["mu_n"], r.get("start", "unsteered"))), marker,
                    color=colour, ms=9)  # fmt: skip
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels([f"mu N {n:g} N" + (", toed in" if st != "unsteered" else "")
                        for n, st in rows], fontsize=8)  # fmt: skip
    ax.axvspan(20, 200, color="C2", alpha=0.12)
    ax.set_xlabel("creep coefficient K per nip [N] (shaded: rubber rollers)")
    ax.set_title("Paper's targets met (green) or missed (red); x: timesteps disagree", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(out_dir / "hold_map.png", dpi=110)
    plt.close(fig)
