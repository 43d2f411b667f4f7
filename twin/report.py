"""Writes a run's outputs into a directory: summary.json, trajectory.npz, the figures.

The summary is written even for a run that failed half-way: it then says so ("completed":
false, "error") and its figures describe the trajectory up to the failure.
"""

from __future__ import annotations

from pathlib import Path

import msgspec

from twin.config import Scenario
from twin.schema import convert, to_builtins
from twin.summary import Summary, summarise, summarise_twin
from twin.trajectory import RunResult


def run_summary(result: RunResult) -> Summary:
    """The run's `Summary`: what ran, how far, and the figures of its trajectory."""
    figures = summarise(result.trajectory)
    twin = (
        summarise_twin(result.trajectory, result.twin, result.scenario.contact.cone_n)
        if result.twin is not None
        else None
    )
    warnings = [*figures.warnings, *(twin.twin_warnings if twin is not None else ())]
    if result.error is not None:
        warnings.insert(0, f"run failed: {result.error}")
    warnings += ignored_keys(result.scenario, result.plant)
    tr = result.trajectory
    twin_fields = {} if twin is None else to_builtins(twin)
    twin_fields.pop("twin_warnings", None)
    twin_fields.pop("twin_valid", None)
    summary = convert(
        {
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
            **{k: v for k, v in to_builtins(figures).items() if k not in ("valid", "warnings")},
            **twin_fields,
            "valid": bool(figures.valid and result.completed and (twin is None or twin.twin_valid)),
            "warnings": warnings,
            "wall_time_s": result.wall_time_s,
        },
        Summary,
        "summary",
    )
    from twin.requirements import judge

    return msgspec.structs.replace(
        summary, requirements=judge(result.scenario.requirements, summary)
    )


def ignored_keys(scenario: Scenario, plant: str) -> list[str]:
    """Warnings for scenario keys the plant does not use although they say something else
    than what it does use."""
    out = []
    if plant == "mujoco" and scenario.initial.delta_m != scenario.sheet.initial_buckle_m:
        out.append(
            f"initial.delta_m = {scenario.initial.delta_m:g} m is not used by the mujoco plant: "
            f"its sheet starts buckled by sheet.initial_buckle_m = "
            f"{scenario.sheet.initial_buckle_m:g} m (the analytic plant starts from "
            f"initial.delta_m)"
        )
    return out


#: `twin run --figures`: none, the paper's Figs 5-8, or those and the twin's slip and buckle.
FIGURES = ("none", "paper", "all")


def write_outputs(result: RunResult, out_dir: Path, figures: str = "all") -> Summary:
    """Write summary.json, scenario.toml (the scenario as run), trajectory.npz (twin.npz for
    the MuJoCo plant), fig5-8.png (`figures` "paper" or "all") and slip.png, buckle.png (the
    MuJoCo plant, "all"); returns the summary."""
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = run_summary(result)
    result.trajectory.save_npz(out_dir / "trajectory.npz")
    if result.twin is not None:
        result.twin.save_npz(out_dir / "twin.npz")
    title = f"{result.scenario.name}, {result.plant} plant"
    if figures != "none":  # matplotlib (0.5 s to import) only when a figure is drawn
        from twin.figures import paper_figures

        paper_figures(result.trajectory, out_dir, title)
    if figures == "all" and result.twin is not None:
        from twin.figures import twin_figures

        twin_figures(result.trajectory, result.twin, out_dir, title)
    (out_dir / "summary.json").write_bytes(summary.encode())
    (out_dir / "scenario.toml").write_text(result.scenario.source_text, encoding="utf-8")
    return summary
