"""One run from a scenario to its outputs: the library call that the command line (`twin run`),
tests and notebooks share.

    import twin
    result = twin.run("paper", plant="mujoco", overrides={"contact.nip_force_n": 3.0})
    result.summary.final_error.x_m, result.passed, result.trajectory.p, result.twin

`run` loads the scenario (a shipped name, a TOML path, or a `Scenario`), applies overrides in
the sweeps' key grammar (`"section.key"`, `"controller.k[3]"`), checks the controller's
parameters, the run's budget and the requirements against the plant before anything runs,
and runs it. Without `out` nothing is written; with `out` it writes the same directory as
`twin run --out` (claimed, locked, staged and published whole: summary.json, scenario.toml,
trajectory.npz, the MCAP recording and its Rerun replay, and the figures asked for), and a run
that fails half-way still leaves them, closed, up to the failure.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from twin.config import Scenario, load_scenario, parse_scenario, with_overrides
from twin.core.errors import ConfigError
from twin.engine.budget import BUDGET_GIB, MAX_STEPS, Estimate, check_run
from twin.outputs.outdir import OutputDir, check_output_file, inside
from twin.records.summary import Summary
from twin.records.trajectory import RunResult, Trajectory, TwinRecord

PLANTS = ("analytic", "mujoco")


@dataclass(frozen=True)
class Run:
    """A finished (or failed) run: its record, its summary with the requirements judged, and
    where its outputs went (None: not written)."""

    result: RunResult
    summary: Summary
    out: Path | None

    @property
    def scenario(self) -> Scenario:
        return self.result.scenario

    @property
    def trajectory(self) -> Trajectory:
        return self.result.trajectory

    @property
    def twin(self) -> TwinRecord | None:
        """What only the MuJoCo twin measures; None on the analytic plant."""
        return self.result.twin

    @property
    def completed(self) -> bool:
        return self.result.completed

    @property
    def passed(self) -> bool:
        """The run completed, is valid and met every requirement of its scenario (the
        verdicts of `twin run`'s exit code)."""
        from twin.records.requirements import with_validity

        return all(v.passed for v in with_validity(self.summary.requirements, self.summary))


def scenario_for(
    scenario: str | Path | Scenario,
    overrides: Mapping[str, Any] | None = None,
    sheet: str | None = None,
) -> Scenario:
    """The scenario to run: loaded, with `overrides` applied and its sheet model replaced by
    `sheet` ("strips" or "shell"), validated as any scenario is (a `ConfigError` names the key)."""
    base = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    changes = dict(overrides or {})
    if sheet is not None:
        changes["sheet.kind"] = sheet
    if not changes:
        return base
    origin = f"scenario {base.name!r} with {', '.join(sorted(changes))}"
    return parse_scenario(with_overrides(base.source_text, changes), origin=origin)


def prepare(scenario: Scenario, plant: str, budget_gib: float = BUDGET_GIB,
            max_steps: int = MAX_STEPS) -> Estimate:  # fmt: skip
    """Everything checked before a run: the plant's name, the controller's parameters (it is
    built once), the run's size against its budget, the requirements against the plant.
    Returns the estimate; bad input is a `ConfigError`."""
    from twin.engine.guard import build_controller
    from twin.records.requirements import check_plant

    if plant not in PLANTS:
        raise ConfigError(f"plant must be one of {list(PLANTS)}, got {plant!r}")
    build_controller(scenario)
    estimate = check_run(scenario, plant, budget_gib, max_steps)
    check_plant(scenario.requirements, plant)
    return estimate


def run(
    scenario: str | Path | Scenario,
    plant: str = "analytic",
    *,
    out: str | Path | None = None,
    overrides: Mapping[str, Any] | None = None,
    sheet: str | None = None,
    figures: str = "none",
    force: bool = False,
    progress: bool = False,
    budget_gib: float = BUDGET_GIB,
    max_steps: int = MAX_STEPS,
    junit: str | Path | None = None,
) -> Run:
    """Run `scenario` on `plant` (module docstring). `figures`: "none", "paper" or "all" (with
    `out`); `force`: clear an `out` made by something else first; `progress`: a progress bar
    on stderr for the twin; `junit`: the run's verdicts as a JUnit report there (inside
    `out`, one of the run's files, published and replaced with them). A run that fails
    half-way returns normally, its result carrying the error (`Run.completed` False); bad
    input raises `ConfigError` before anything runs."""
    if out is not None:  # the recording's writer server boots while the rest is imported
        from twin.outputs.recording import server

        server.start()
    sc = scenario_for(scenario, overrides, sheet)
    estimate = prepare(sc, plant, budget_gib, max_steps)
    report = None if junit is None else Path(junit)
    if report is not None:
        check_report(report, None if out is None else Path(out), force)
    if out is None:
        done = _in_memory(sc, plant, estimate, progress)
    else:
        done = _to_directory(sc, plant, Path(out), estimate, figures, force, progress, report)
    if report is not None and not inside(report, done.out):
        write_report(done, report)
    return done


def check_report(junit: Path, out: Path | None, force: bool) -> None:
    """A JUnit path a run may write (`twin.outputs.outdir.check_output_file`); inside the run's own
    directory an .xml name, which no other output of a run has."""
    check_output_file(junit, "--junit", owned=out, force=force)
    if inside(junit, out) and junit.suffix != ".xml":
        raise ConfigError(
            f"--junit {str(junit)!r} is inside the run's --out: name it *.xml, so that it "
            f"cannot take the name of one of the run's own files"
        )


def write_report(done: Run, path: Path) -> None:
    """The run's verdicts (its requirements and its validity) as JUnit XML at `path`."""
    from twin.records.requirements import with_validity, write_junit

    summary = done.summary
    suite = f"{summary.scenario} ({summary.plant} plant)"
    verdicts = with_validity(summary.requirements, summary)
    write_junit(path, [(suite, verdicts, summary.wall_time_s or 0.0)])


def _simulate(scenario: Scenario, plant: str, estimate: Estimate, progress: bool,
              sinks: list[Any]) -> RunResult:  # fmt: skip
    from twin.engine.loop import run_analytic, run_mujoco
    from twin.outputs.progress import Progress, ProgressSink

    if plant == "analytic":
        return run_analytic(scenario, sinks=sinks)
    bar = Progress(estimate.samples, "twin", quiet=not progress)
    result = run_mujoco(scenario, sinks=[*sinks, ProgressSink(bar)])
    bar.close()
    return result


def _in_memory(scenario: Scenario, plant: str, estimate: Estimate, progress: bool) -> Run:
    from twin.outputs.report import run_summary

    result = _simulate(scenario, plant, estimate, progress, [])
    return Run(result, run_summary(result), None)


def _to_directory(scenario: Scenario, plant: str, out: Path, estimate: Estimate,
                  figures: str, force: bool, progress: bool,
                  report: Path | None) -> Run:  # fmt: skip
    from twin.core.errors import published_name, writing
    from twin.engine.stop import stop_on_signals
    from twin.outputs.recording import McapRecorder
    from twin.outputs.report import FigureDrawing, write_records

    # SIGINT and SIGTERM are noted from the claim to the publish: the loop ends at the next
    # sample, and once it has ended the outputs are finished and published whole.
    with (
        stop_on_signals(),
        OutputDir(out, "run", force=force) as claimed,
        writing(out, "write into", staged=(claimed.staging, out)),
    ):
        for folder in claimed.leftovers:
            print(f"twin: warning: {folder} holds what a twin process that was killed had "
                  "written (a recording so far, `twin info` reads it); kept",
                  file=sys.stderr)  # fmt: skip
        mcap = claimed.staging / f"{scenario.name}.mcap"
        rrd = claimed.staging / f"{scenario.name}.rrd"
        with McapRecorder.for_scenario(mcap, scenario, plant, replay=rrd) as recorder:
            result = _simulate(scenario, plant, estimate, progress, [recorder])
            # The records first (a full disk then fails on the outputs in one order: the
            # replay after them), then the recording closed: its writer process finishes
            # the replay while forked workers draw the figures.
            summary = write_records(result, claimed.staging)
            drawing = FigureDrawing(result, claimed.staging, figures)
            recorder.close(summary)
        done = Run(result, summary, out)
        try:
            if report is not None and inside(report, out):
                write_report(done, claimed.staging / report.resolve().relative_to(out.resolve()))
            # The replay, from the blocks the writer was sent (equal to reading the file back).
            recorder.wait_replay()
            drawing.wait()
        except OSError as exc:  # the outputs after the summary (a full disk): it says so
            drawing.cancel()
            name = published_name(exc.filename or out, (claimed.staging, out))
            _outputs_incomplete(claimed.staging / "summary.json", summary, name, exc)
            raise ConfigError(
                f"cannot write {name!r}: {exc.strerror or exc}; the run's other outputs are "
                f"kept, and its summary.json says that this one is missing"
            ) from exc
    return done


def _outputs_incomplete(path: Path, summary: Summary, name: str, exc: OSError) -> None:
    """summary.json rewritten as incomplete, naming the output that could not be written (the
    failed output's partial file is gone by now, which frees what it held)."""
    import msgspec

    marked = msgspec.structs.replace(
        summary, completed=False,
        error=f"the run's outputs are incomplete: cannot write {name}: {exc.strerror or exc}",
    )  # fmt: skip
    path.write_bytes(marked.encode())
