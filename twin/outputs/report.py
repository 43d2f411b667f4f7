"""Writes a run's outputs into a directory: summary.json, trajectory.npz, the figures.

The summary is written even for a run that failed half-way: it then says so ("completed":
false, "error") and its figures describe the trajectory up to the failure.
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import signal
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import msgspec

from twin.config import Scenario
from twin.core.errors import TwinError
from twin.core.schema import convert, to_builtins
from twin.records.summary import (
    STRETCH_THRESHOLD_M,
    TWIN_STRETCH_THRESHOLD_M,
    Summary,
    estimation,
    summarise,
    summarise_twin,
)
from twin.records.trajectory import RunResult


def run_summary(result: RunResult) -> Summary:
    """The run's `Summary`: what ran, how far, and the figures of its trajectory."""
    threshold = STRETCH_THRESHOLD_M if result.twin is None else TWIN_STRETCH_THRESHOLD_M
    figures = summarise(result.trajectory, result.scenario.summary.late_fraction, threshold)
    twin = (
        summarise_twin(result.trajectory, result.twin, result.scenario.contact.cone_n)
        if result.twin is not None
        else None
    )
    flags = result.sliding
    sliding = 0.0 if flags is None or len(flags) == 0 else float(flags.mean(axis=0).max())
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
            "sliding_fraction": sliding,
            **twin_fields,
            "estimation": None if (est := estimation(tr)) is None else to_builtins(est),
            "valid": bool(figures.valid and result.completed and (twin is None or twin.twin_valid)),
            "warnings": warnings,
            "wall_time_s": result.wall_time_s,
        },
        Summary,
        "summary",
    )
    from twin.records.requirements import judge

    return msgspec.structs.replace(
        summary, requirements=judge(result.scenario.requirements, summary)
    )


def ignored_keys(scenario: Scenario, plant: str) -> list[str]:
    """Warnings for scenario keys the plant does not use although they say something else
    than what it does use. A zero `initial.delta_m` (the paper's start, which every shipped
    scenario keeps for the analytic plant) is not one: no sheet can start on the twin without
    a buckle (flat, it is already at the stretch limit), so zero cannot mean that there."""
    out = []
    if (plant == "mujoco" and scenario.initial.delta_m != 0.0
            and scenario.initial.delta_m != scenario.sheet.initial_buckle_m):  # fmt: skip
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
    the MuJoCo plant) and the figures (`FigureDrawing`, waited for); returns the summary."""
    summary = write_records(result, out_dir)
    FigureDrawing(result, out_dir, figures).wait()
    return summary


def write_records(result: RunResult, out_dir: Path) -> Summary:
    """summary.json, scenario.toml and the trajectory's .npz files; returns the summary."""
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = run_summary(result)
    result.trajectory.save_npz(out_dir / "trajectory.npz")
    if result.twin is not None:
        result.twin.save_npz(out_dir / "twin.npz")
    (out_dir / "summary.json").write_bytes(summary.encode())
    (out_dir / "scenario.toml").write_text(result.scenario.source_text, encoding="utf-8")
    return summary


def _draw(group: str, result: RunResult, out_dir: Path) -> None:
    """One group of figures: "paper" (fig5-8.png) or "twin" (slip.png, buckle.png)."""
    title = f"{result.scenario.name}, {result.plant} plant"
    if group == "paper":
        from twin.outputs.figures import paper_figures

        paper_figures(result.trajectory, out_dir, title)
    else:
        from twin.outputs.figures import twin_figures

        assert result.twin is not None
        twin_figures(result.trajectory, result.twin, out_dir, title)


def _die_with_parent() -> None:
    """Linux: the kernel kills this worker when the twin process dies (its figures would
    go into a staging folder nobody publishes)."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)


_PR_SET_PDEATHSIG = 1


def _draw_in_worker(group: str, result: RunResult, out_dir: Path, conn: Connection) -> None:
    from twin.outputs.outdir import release_inherited

    release_inherited((conn.fileno(),))  # the directory's lock is the twin process's
    _die_with_parent()
    try:
        _draw(group, result, out_dir)
        conn.send(None)
    except OSError as exc:  # a full disk: raised again in the command's process
        conn.send(OSError(exc.errno, exc.strerror, exc.filename))
    except Exception as exc:  # named in the command's process
        conn.send(f"{type(exc).__name__}: {exc}")


class FigureDrawing:
    """A run's figures (`figures`: "none", "paper": the paper's Figs 5-8, "all": those and,
    for the MuJoCo plant, slip.png and buckle.png), drawn while the command goes on.

    Rendering is most of a `twin run` (about 0.35 s a figure and 0.5 s to import matplotlib,
    here): each group is drawn by a forked worker, which inherits the result, in parallel
    with the recording's replay and with the other group. Forked before Rerun starts its
    threads; the workers use matplotlib only (not numba or MuJoCo, which the fork may catch
    mid-way). `wait()` before the outputs are
    published; a figure that fails is a `TwinError` naming it. On one core, or with
    `background` false, they are drawn here, one after the other."""

    def __init__(self, result: RunResult, out_dir: Path, figures: str,
                 background: bool = True) -> None:  # fmt: skip
        groups = [] if figures == "none" or len(result.trajectory) < 2 else ["paper"]
        if figures == "all" and result.twin is not None and len(result.trajectory) >= 2:
            groups.append("twin")
        self._workers: list[tuple[str, Any, Connection]] = []
        if not background or (os.cpu_count() or 1) < 2:
            for group in groups:
                _draw(group, result, out_dir)
            return
        context = multiprocessing.get_context("fork")
        for group in groups:
            mine, theirs = context.Pipe(duplex=False)
            worker = context.Process(target=_draw_in_worker, args=(group, result, out_dir, theirs),
                                     name=f"nipstwin-figures-{group}")  # fmt: skip
            worker.start()
            theirs.close()
            self._workers.append((group, worker, mine))

    def wait(self) -> None:
        """Every figure written, or a `TwinError` naming the group that failed (an `OSError`,
        such as a full disk, raised as it is)."""
        failures, written = [], None
        for group, worker, conn in self._workers:
            try:
                problem = conn.recv()
            except EOFError:
                problem = "the worker ended without a word"
            worker.join()
            if isinstance(problem, OSError):
                written = problem
            elif problem is not None:
                failures.append(f"{group} figures: {problem}")
        self._workers = []
        if written is not None:
            raise written
        if failures:
            raise TwinError(f"drawing the figures failed: {'; '.join(failures)}")

    def cancel(self) -> None:
        """The workers stopped and gone (their figures will not be published)."""
        for _, worker, conn in self._workers:
            worker.kill()
            worker.join()
            conn.close()
        self._workers = []
