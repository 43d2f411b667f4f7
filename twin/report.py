"""Writes a run's outputs into a directory: summary.json, trajectory.npz, the figures.

The summary is written even for a run that failed half-way: it then says so ("completed":
false, "error") and its figures describe the trajectory up to the failure.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from twin.figures import paper_figures, twin_figures
from twin.summary import summarise, summarise_twin
from twin.trajectory import RunResult


def json_safe(value: Any) -> Any:
    """JSON has no NaN: an undefined figure (e.g. never settled) is written as null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list):
        return [json_safe(v) for v in value]
    return value


def run_summary(result: RunResult) -> dict[str, Any]:
    figures = summarise(result.trajectory)
    twin = (
        summarise_twin(result.trajectory, result.twin, result.scenario.contact.cone_n)
        if result.twin is not None
        else {}
    )
    warnings = list(figures.pop("warnings")) + list(twin.pop("twin_warnings", []))
    if result.error is not None:
        warnings.insert(0, f"run failed: {result.error}")
    tr = result.trajectory
    return {
        "scenario": result.scenario.name,
        "plant": result.plant,
        "duration_s": float(tr.time_s[-1]),
        "requested_duration_s": result.scenario.duration_s,
        "completed": result.completed,
        "sheet": result.scenario.sheet.kind.value if result.plant == "mujoco" else None,
        "error": None if result.error is None else str(result.error),
        "buckle_convention": (
            result.scenario.analytic.buckle_convention
            if result.plant == "analytic"
            else result.scenario.simulation.controller_convention
        ).value,
        "step_s": float(tr.time_s[1] - tr.time_s[0]) if len(tr) > 1 else None,
        **figures,
        **twin,
        "valid": bool(figures["valid"] and result.completed),
        "warnings": warnings,
        "wall_time_s": result.wall_time_s,
    }


def write_outputs(result: RunResult, out_dir: Path) -> dict[str, Any]:
    """Write summary.json, trajectory.npz (twin.npz for the MuJoCo plant), fig5-8.png (and
    slip.png, buckle.png for the MuJoCo plant); returns the summary."""
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = json_safe(run_summary(result))
    result.trajectory.save_npz(out_dir / "trajectory.npz")
    if result.twin is not None:
        result.twin.save_npz(out_dir / "twin.npz")
    title = f"{result.scenario.name}, {result.plant} plant"
    paper_figures(result.trajectory, out_dir, title)
    if result.twin is not None:
        twin_figures(result.trajectory, result.twin, out_dir, title)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    return summary
