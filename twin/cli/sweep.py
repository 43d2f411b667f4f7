"""`twin sweep` and `twin study`: many runs, journalled and resumable."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from twin.cli.common import (
    EXIT_FAILED,
    EXIT_OK,
    EXIT_REQUIREMENT,
    FORCE_HELP,
    count,
    worker_count,
)
from twin.core.errors import ConfigError
from twin.core.schema import read_text
from twin.engine.budget import MAX_RUNS
from twin.experiments.studies import STUDIES
from twin.outputs.progress import Bar


def add(sub: Any) -> None:
    """Register sweep and study on the `twin` parser's subcommands."""
    sw = sub.add_parser("sweep", help="a sweep spec: grids and random draws of a scenario")
    sw.set_defaults(func=_sweep)
    sw.add_argument("spec", type=Path, help="sweep spec TOML, or a shipped one by name (envelope)")
    sw.add_argument("--out", type=Path, required=True)
    sw.add_argument("--workers", type=int, default=2, help="local processes (default 2)")
    sw.add_argument("--force", action="store_true", help=FORCE_HELP)
    sw.add_argument("--quiet", action="store_true", help="no progress output")
    sw.add_argument("--max-runs", type=count, default=MAX_RUNS,
                    help=f"refuse a sweep of more runs (default {MAX_RUNS:,})")  # fmt: skip
    sw.add_argument(
        "--ray", metavar="ADDRESS", help="run on a Ray cluster ('auto', an address, or 'local')"
    )
    sw.add_argument(
        "--fail-on", choices=FAIL_ON, default="error",
        help="the exit code's rule: 'error' (default): 1 when a run failed (raised, or stopped "
             "before its end); 'requirements': that, or 3 when a run missed a requirement or was "
             "invalid; 'never': "
             "0 whenever the sweep itself finished",
    )  # fmt: skip
    study = sub.add_parser("study", help="studies of the twin")
    study_sub = study.add_subparsers(dest="study", required=True)
    for name, registered in STUDIES.items():
        one = study_sub.add_parser(name, help=registered.help)
        one.set_defaults(func=_study)
        one.add_argument("--quick", action="store_true", help="the ends of every sweep (< 2 min)")
        one.add_argument("--out", type=Path, required=True)
        one.add_argument("--workers", type=int, default=2, help="processes (default 2)")
        one.add_argument("--force", action="store_true", help=FORCE_HELP)
        one.add_argument("--quiet", action="store_true", help="no progress output")
        one.add_argument(
            "--family", action="append", choices=registered.families,
            help="only these families of cases (repeatable; default all)",
        )  # fmt: skip
        one.add_argument(
            "--ray", metavar="ADDRESS", help="run on a Ray cluster ('auto', an address, or 'local')"
        )


#: `twin sweep --fail-on`: which runs fail the command.
FAIL_ON = ("error", "requirements", "never")


def _sweep(args: argparse.Namespace) -> int:
    from twin.experiments.sweep import parse_spec, sweep

    shipped = Path(__file__).resolve().parents[1] / "sweeps" / f"{args.spec}.toml"
    if not args.spec.is_file() and shipped.is_file():
        args.spec = shipped  # a shipped spec by name, e.g. `twin sweep envelope`
    if not args.spec.is_file():
        raise ConfigError(f"sweep spec {str(args.spec)!r} does not exist")
    workers = worker_count(args.workers, args.ray)
    spec = parse_spec(read_text(args.spec, "sweep spec"), origin=str(args.spec))

    start = time.perf_counter()
    progress = Bar("runs", args.quiet)
    out = sweep(spec, args.out, workers=workers, ray_address=args.ray, progress=progress,
                force=args.force, max_runs=args.max_runs)  # fmt: skip
    rows = out["rows"]
    passed = sum(1 for r in rows if r["pass"])
    print(
        f"  {len(rows)} runs ({time.perf_counter() - start:.1f} s): {passed} pass, "
        f"{len(rows) - passed} fail, {sum(1 for r in rows if r.get('error'))} raised; "
        f"{len(out['boundary'])} boundary points"
    )
    print(f"  results: {args.out / 'results.parquet'}, report: {args.out / 'report.md'}")
    return _sweep_exit(rows, args.fail_on)


def _sweep_exit(rows: list[dict[str, Any]], fail_on: str) -> int:
    """`--fail-on`'s exit code over a sweep's runs: 1 for runs that failed (an error, or a
    run that stopped before its end), 3 for runs that missed a requirement or are invalid, 0
    otherwise."""
    if fail_on == "never":
        return EXIT_OK
    failed = [r["key"] for r in rows if r.get("error") or not r.get("completed", False)]
    if failed:
        print(f"twin: {len(failed)} of {len(rows)} runs failed (e.g. {failed[:3]}; their "
              "errors are in results.parquet and report.md)", file=sys.stderr)  # fmt: skip
        return EXIT_FAILED
    missed = [r["key"] for r in rows if not r["pass"]]
    if fail_on == "requirements" and missed:
        print(f"twin: {len(missed)} of {len(rows)} runs missed their requirements (e.g. "
              f"{missed[:3]}; which ones is in results.parquet's failed column)",
              file=sys.stderr)  # fmt: skip
        return EXIT_REQUIREMENT
    return EXIT_OK


def _study(args: argparse.Namespace) -> int:
    workers = worker_count(args.workers, args.ray)
    study = STUDIES[args.study]
    start = time.perf_counter()
    rows = study.run(
        args.out, quick=args.quick, workers=workers, progress=Bar("cases", args.quiet),
        families=args.family, ray_address=args.ray, force=args.force,
    )  # fmt: skip
    print(f"  {len(rows)} cases in {time.perf_counter() - start:.0f} s: {study.headline(rows)}")
    print(f"  report: {args.out / 'report.md'}")
    return EXIT_OK
