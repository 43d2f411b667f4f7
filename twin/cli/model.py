"""`twin model export` (the composed MJCF with its home keyframe) and `twin scenarios`."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from twin.cli.common import EXIT_OK, command_failed
from twin.config import shipped_scenarios
from twin.core.errors import TwinError


def add(sub: Any) -> None:
    """Register model export and scenarios on the `twin` parser's subcommands."""
    model = sub.add_parser("model", help="the composed MuJoCo model")
    model_sub = model.add_subparsers(dest="model_command", required=True)
    export = model_sub.add_parser("export", help="write the composed MJCF of a scenario")
    export.set_defaults(func=_export)
    export.add_argument("scenario")
    export.add_argument("file", type=Path)
    sub.add_parser("scenarios", help="list the shipped scenarios").set_defaults(func=_scenarios)


def _export(args: argparse.Namespace) -> int:
    from twin.pipeline import scenario_for
    from twin.plants.mujoco.plant import export_xml

    scenario, path = scenario_for(args.scenario), args.file
    try:
        export_xml(scenario, path)
    except TwinError as exc:
        return command_failed(exc, "export")
    print(f"wrote {path} (the composed model of scenario {scenario.name!r})")
    return EXIT_OK


def _scenarios(args: argparse.Namespace) -> int:
    print("\n".join(shipped_scenarios()))
    return EXIT_OK
