"""The no-slip study (`twin study noslip`): where the paper's no-slip assumption holds for a
real rubber roller, measured on the twin's physical creep law (`twin.nips`), and how far
MuJoCo's own soft friction is from one. Its cases are in `twin.studies.noslip_cases`, its
report in `twin.studies.noslip_report`; this module runs one case and the whole study.

Families of cases, each a variation of the shipped `paper` scenario:

- **traction**: the traction-curve rig (`twin.traction`) of the typical roller along and
  across the heading, of a stiff roller, and of MuJoCo's own friction;
- **closed loop**: the paper's controller on the paper scenario, over the nips' creep
  coefficient K (20-10000 N, a rubber roller is 20-200 N) and the cone mu N;
- **open loop** (the `manoeuvre` controller, 80 ms, sheet square and centred): straight feed against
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

import hashlib
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from twin.config import Scenario
from twin.errors import SimulationError, TwinError
from twin.outdir import OutputDir, read_journal
from twin.schema import json_text, to_builtins
from twin.studies.noslip_cases import (
    DIVERGENCE_TOL_M,
    DIVERGENCE_TOL_RAD,
    TARGET_DELTA_M,
    TARGET_PHI_RAD,
    TARGET_X_M,
    Case,
    cases,
    scenario_for,
)
from twin.studies.noslip_report import write_report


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
    force: bool = False,
) -> list[dict[str, Any]]:
    """Run every case, or those of `families`, through the sweep engine's pool
    (`twin.sweep.map_tasks`: local processes or Ray); write results.json, report.md and the
    figures. Resumable: each finished case is journalled (`cases.jsonl`) and a rerun into
    the same directory runs only the cases the journal lacks."""

    wanted = [c for c in cases(quick) if families is None or c.family in families]
    with OutputDir(out_dir, "study", {"study": "noslip"}, force=force,
                   in_place=("cases.jsonl", "cases/")) as out:  # fmt: skip
        rows = _run_cases(wanted, out, workers, ray_address, progress)
        (out.staging / "results.json").write_text(json_text(rows) + "\n")
        write_report(rows, out.staging, quick)
    return rows


def _run_cases(
    wanted: list[Case],
    out: OutputDir,
    workers: int,
    ray_address: str | None,
    progress: Callable[[int, int, str], None] | None,
) -> list[dict[str, Any]]:
    """The cases the journal lacks, journalled as they finish; every wanted row, in order."""
    from twin.sweep import map_tasks

    out_dir = out.path
    journal = out_dir / "cases.jsonl"
    done = {row["name"]: row for row in read_journal(journal) if "name" in row}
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
    return [done[c.name] for c in wanted]  # in the catalogue's order, however they finished


def noslip_headline(rows: list[dict[str, Any]]) -> str:
    failed = sum(1 for r in rows if r.get("error"))
    holds = sum(1 for r in rows if r.get("holds"))
    return (
        f"the no-slip assumption holds in {holds}, fails in {len(rows) - holds - failed}, "
        f"{failed} runs failed"
    )
