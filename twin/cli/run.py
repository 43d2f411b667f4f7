"""`twin run` (a scenario to its outputs, through `twin.pipeline`) and `twin check` (requirements
judged on a finished run's directory)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from twin.cli.common import (
    EXIT_FAILED,
    FORCE_HELP,
    JUNIT_HELP,
    NOTE_BYTES,
    WRITE_INSIDE_HELP,
    print_table,
    requirements_exit,
)
from twin.config import load_scenario, shipped_scenarios
from twin.core.errors import ConfigError, TwinError
from twin.core.schema import read_text
from twin.engine.budget import BUDGET_GIB, MAX_STEPS
from twin.outputs.outdir import check_output_file
from twin.outputs.report import FIGURES
from twin.records.requirements import (
    check_plant,
    judge,
    parse_requirements,
    print_verdicts,
    with_validity,
    write_junit,
)
from twin.records.summary import Summary


def add(sub: Any) -> None:
    """Register run and check on the `twin` parser's subcommands."""
    run = sub.add_parser("run", help="run a scenario and write its outputs")
    run.set_defaults(func=_run)
    run.add_argument(
        "scenario", help=f"a shipped scenario name ({', '.join(shipped_scenarios())}) or a path"
    )
    run.add_argument("--plant", choices=["analytic", "mujoco"], default="analytic")
    run.add_argument(
        "--sheet",
        choices=["strips", "shell"],
        help="sheet model of the MuJoCo plant (default: the scenario's)",
    )
    run.add_argument("--out", type=Path, required=True, help="output directory")
    run.add_argument("--force", action="store_true", help=FORCE_HELP)
    run.add_argument("--junit", type=Path, metavar="FILE", help=JUNIT_HELP)
    run.add_argument("--quiet", action="store_true", help="no progress output")
    run.add_argument(
        "--figures", choices=FIGURES, default="none",
        help="PNG figures to draw: none (default: the MCAP and its Rerun replay hold every "
             "signal), the paper's Figs 5-8, or those and the twin's (about 0.4 s each)",
    )  # fmt: skip
    run.add_argument(
        "--budget-gib",
        type=float,
        default=BUDGET_GIB,
        help=f"refuse a run whose memory or outputs exceed this (default {BUDGET_GIB})",
    )
    run.add_argument(
        "--max-steps", type=int, default=MAX_STEPS,
        help=f"refuse a run of more integration steps (default {MAX_STEPS:,})",
    )  # fmt: skip
    check = sub.add_parser("check", help="judge requirements on a finished run's directory")
    check.set_defaults(func=_check)
    check.add_argument("dir", type=Path, help="a run's --out directory")
    check.add_argument(
        "--require",
        type=Path,
        metavar="FILE.toml",
        help="[[requirements]] to judge (default: the run's own scenario's)",
    )
    check.add_argument("--junit", type=Path, metavar="FILE", help=JUNIT_HELP)
    check.add_argument("--force", action="store_true", help=WRITE_INSIDE_HELP)


def _run(args: argparse.Namespace) -> int:
    from twin.pipeline import prepare, run, scenario_for

    scenario = scenario_for(args.scenario, sheet=args.sheet)
    # The controller checks its parameters, and the run its budget, before any output.
    estimate = prepare(scenario, args.plant, args.budget_gib, args.max_steps)
    if max(estimate.memory_bytes, estimate.disk_bytes) > NOTE_BYTES:
        print(f"twin: note: this run is large: {estimate.describe()}", file=sys.stderr)
    try:
        done = run(scenario, args.plant, out=args.out, figures=args.figures, force=args.force,
                   progress=not args.quiet, budget_gib=args.budget_gib,
                   max_steps=args.max_steps, junit=args.junit)  # fmt: skip
    except TwinError as exc:
        if isinstance(exc, ConfigError):
            raise
        final = args.out / f"{scenario.name}.mcap"
        print(f"twin: run failed: {exc} (recording so far, closed: {final})", file=sys.stderr)
        return EXIT_FAILED
    summary = done.summary
    verdicts = with_validity(summary.requirements, summary)
    print_table(summary)
    print_verdicts(verdicts)
    print(f"  outputs in {args.out}/")
    if not done.completed:
        print(f"twin: run failed: {done.result.error}", file=sys.stderr)
        return EXIT_FAILED
    return requirements_exit(verdicts)


def _check(args: argparse.Namespace) -> int:
    """Requirements judged on a finished run's directory, without running it again."""
    summary_path = args.dir / "summary.json"
    if not summary_path.is_file():
        raise ConfigError(f"{str(args.dir)!r} holds no summary.json: not a finished run's --out")
    if args.junit is not None:
        reads = [summary_path, args.dir / "scenario.toml", *filter(None, [args.require])]
        check_output_file(args.junit, "--junit", inputs=reads, force=args.force)
    summary = Summary.decode(read_text(summary_path, "summary"))
    if args.require is not None:
        requirements = parse_requirements(read_text(args.require, "requirements file"),
                                          str(args.require))  # fmt: skip
    else:
        requirements = load_scenario(args.dir / "scenario.toml").requirements
    check_plant(requirements, summary.plant)
    verdicts = with_validity(judge(requirements, summary), summary)
    print(f"  {args.dir}: scenario {summary.scenario!r} on the {summary.plant} plant, "
          f"completed {summary.completed}")  # fmt: skip
    print_verdicts(verdicts)
    if args.junit is not None:
        write_junit(args.junit, [(f"{summary.scenario} ({summary.plant} plant)", verdicts, 0.0)])
    if not summary.completed:
        print(f"twin: the run did not complete: {summary.error}", file=sys.stderr)
        return EXIT_FAILED
    return requirements_exit(verdicts)
