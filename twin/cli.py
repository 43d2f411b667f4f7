"""The `twin` command line: parse, build the config, call the library, print a short summary.

Exit codes: 0 ok, 2 bad input (a `ConfigError`, or a usage error), 1 the run failed.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from twin.config import Scenario, SheetKind, load_scenario, shipped_scenarios
from twin.errors import ConfigError, TwinError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="twin", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a scenario and write its outputs")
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
    model = sub.add_parser("model", help="the composed MuJoCo model")
    model_sub = model.add_subparsers(dest="model_command", required=True)
    export = model_sub.add_parser("export", help="write the composed MJCF of a scenario")
    export.add_argument("scenario")
    export.add_argument("file", type=Path)
    sub.add_parser("scenarios", help="list the shipped scenarios")
    return parser


def _fmt(value: Any, scale: float = 1.0, unit: str = "", digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    return f"{value * scale:.{digits}g} {unit}".rstrip()


def print_table(summary: dict[str, Any]) -> None:
    b, st, fe = summary["buckle"], summary["settling_time_s"], summary["final_error"]
    rows = [
        ("scenario / plant", f"{summary['scenario']} / {summary['plant']}"),
        ("simulated", _fmt(summary["duration_s"], unit="s")),
        ("peak buckle", f"{_fmt(b['peak_m'], 1e6, 'um')} at {_fmt(b['peak_time_s'], unit='s')}"),
        ("min buckle (t > 0)", _fmt(b["min_m"], 1e6, "um")),
        ("stretched", str(b["stretched"])),
        ("settling x, y, phi, delta",
         ", ".join(_fmt(st[k], 1e3, "ms") for k in ("x", "y", "phi", "delta"))),
        ("final error x, y", f"{_fmt(fe['x_m'], 1e6, 'um')}, {_fmt(fe['y_m'], 1e6, 'um')}"),
        ("final error phi, delta",
         f"{_fmt(fe['phi_rad'], 1e3, 'mrad')}, {_fmt(fe['delta_m'], 1e6, 'um')}"),
        ("peak steer 1, 2",
         ", ".join(_fmt(math.degrees(v), unit="deg") for v in summary["steer_peak_rad"])),
        ("valid", str(summary["valid"])),
        *_twin_rows(summary),
        ("wall time", _fmt(summary["wall_time_s"], unit="s", digits=3)),
    ]  # fmt: skip
    width = max(len(k) for k, _ in rows)
    for key, value in rows:
        print(f"  {key:<{width}}  {value}")
    for warning in summary["warnings"]:
        print(f"  warning: {warning}")


def with_sheet_kind(scenario: Scenario, kind: str) -> Scenario:
    """The scenario with its sheet model replaced (`--sheet`)."""
    return dataclasses.replace(
        scenario, sheet=dataclasses.replace(scenario.sheet, kind=SheetKind(kind))
    )


def _export(scenario: Scenario, path: Path) -> int:
    from twin.mjcf import export_xml

    try:
        export_xml(scenario, path)
    except ConfigError as exc:
        print(f"twin: bad input: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except TwinError as exc:
        print(f"twin: export failed: {exc}", file=sys.stderr)
        return EXIT_FAILED
    print(f"wrote {path} (the composed model of scenario {scenario.name!r})")
    return EXIT_OK


def _twin_rows(summary: dict[str, Any]) -> list[tuple[str, str]]:
    if "slip" not in summary:
        return []
    s1, s2 = summary["slip"]["nip1"], summary["slip"]["nip2"]
    div = summary["model_divergence"]
    return [
        ("max slip ratio 1, 2", f"{_fmt(s1['max_ratio'])}, {_fmt(s2['max_ratio'])}"),
        ("sliding 1, 2", f"{s1['sliding_fraction']:.1%}, {s2['sliding_fraction']:.1%}"),
        ("twin - analytic x, phi",
         f"{_fmt(div['x_m'], 1e6, 'um')}, {_fmt(div['phi_rad'], 1e3, 'mrad')}"),
        ("twin - analytic delta", _fmt(div["delta_m"], 1e6, "um")),
        ("real-time factor", _fmt(summary["real_time_factor"], digits=3)),
    ]  # fmt: skip


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.command == "scenarios":
        print("\n".join(shipped_scenarios()))
        return EXIT_OK
    try:
        scenario = load_scenario(args.scenario)
        if getattr(args, "sheet", None):
            scenario = with_sheet_kind(scenario, args.sheet)
    except ConfigError as exc:
        print(f"twin: bad input: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.command == "model":
        return _export(scenario, args.file)
    # Imported here so that `twin scenarios` and bad input answer without loading matplotlib.
    from twin.loop import run_analytic, run_mujoco
    from twin.report import write_outputs

    try:
        result = run_analytic(scenario) if args.plant == "analytic" else run_mujoco(scenario)
        summary = write_outputs(result, args.out)
    except ConfigError as exc:
        print(f"twin: bad input: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except TwinError as exc:
        print(f"twin: run failed: {exc}", file=sys.stderr)
        return EXIT_FAILED
    print_table(summary)
    print(f"  outputs in {args.out}/")
    if not result.completed:
        print(f"twin: run failed: {result.error}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
