"""`twin compare`: a run against a baseline run, signal by signal."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from twin.cli.common import (
    EXIT_OK,
    EXIT_REQUIREMENT,
    JUNIT_HELP,
    WRITE_INSIDE_HELP,
    tolerance,
)
from twin.outputs.compare import ATOL_M, ATOL_RAD, ATOL_RATE
from twin.outputs.outdir import check_output_file
from twin.records.requirements import write_junit


def add(sub: Any) -> None:
    """Register compare on the `twin` parser's subcommands."""
    compare = sub.add_parser("compare", help="compare a run with a baseline run, signal by signal")
    compare.set_defaults(func=_compare)
    compare.add_argument("baseline", type=Path)
    compare.add_argument("candidate", type=Path)
    compare.add_argument("--atol-m", type=tolerance, default=ATOL_M,
                         help=f"tolerance of x, y, delta (default {ATOL_M:g} m)")  # fmt: skip
    compare.add_argument(
        "--atol-rad",
        type=tolerance,
        default=ATOL_RAD,
        help=f"tolerance of phi and the wheel angles (default {ATOL_RAD:g} rad)",
    )
    compare.add_argument(
        "--atol-rate",
        type=tolerance,
        default=ATOL_RATE,
        help=f"tolerance of wheel rates and slip (default {ATOL_RATE:g} /s)",
    )
    compare.add_argument("--figure", type=Path, default=None,
                         help="the differences over time (default: compare.png beside the "
                              "--junit report; none without either)")  # fmt: skip
    compare.add_argument("--junit", type=Path, metavar="FILE", help=JUNIT_HELP)
    compare.add_argument("--force", action="store_true", help=WRITE_INSIDE_HELP)


def _compare(args: argparse.Namespace) -> int:
    from twin.outputs import compare

    figure = args.figure
    if figure is None and args.junit is not None:
        figure = args.junit.parent / "compare.png"
    reads = [d / name for d in (args.baseline, args.candidate) for name in compare.READS]
    for option, path in (("--junit", args.junit), ("--figure", figure)):
        if path is not None:
            check_output_file(path, option, inputs=reads, force=args.force)
    base, cand = compare.load_run(args.baseline), compare.load_run(args.candidate)
    differences, warnings = compare.compare_runs(
        base, cand, args.atol_m, args.atol_rad, args.atol_rate
    )
    for warning in warnings:
        print(f"twin: warning: {warning}", file=sys.stderr)
    width = max(len(d.signal) for d in differences)
    print(f"  {'signal':<{width}}  {'max |difference|':>18}  {'at t [s]':>10}  tolerance")
    for d in differences:
        mark = "" if d.within else "  DIFFERS"
        print(f"  {d.signal:<{width}}  {d.max_abs:>12.4g} {d.unit:<5}  {d.at_time_s:>10.6g}  "
              f"{d.tolerance:g}{mark}")  # fmt: skip
    a, b = compare.headline(base.summary), compare.headline(cand.summary)
    print(f"\n  {'':<18}  {'baseline':>16}  {'candidate':>16}")
    for key in a:
        print(f"  {key:<18}  {a[key]:>16}  {b.get(key, 'n/a'):>16}")
    if figure is not None:
        compare.figure(base, cand, figure)
        print(f"  differences over time: {figure}")
    verdicts = compare.verdicts(differences)
    if args.junit is not None:
        write_junit(args.junit, [(f"compare {cand.summary.scenario}", verdicts, 0.0)])
    worst = [d for d in differences if not d.within]
    if worst:
        top = max(worst, key=lambda d: d.max_abs / d.tolerance if d.tolerance > 0 else math.inf)
        print(
            f"twin: {len(worst)} signals differ beyond their tolerance; most: {top.signal} by "
            f"{top.max_abs:.4g} {top.unit} at t = {top.at_time_s:.6g} s",
            file=sys.stderr,
        )
        return EXIT_REQUIREMENT
    return EXIT_OK
