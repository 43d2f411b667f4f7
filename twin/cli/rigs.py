"""`twin traction` (the traction-curve and step rigs) and `twin creep-coefficient` (K and sigma
of a rubber roller from rolling-contact theory)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from twin.cli.common import (
    EXIT_OK,
    FORCE_HELP,
    bad_input,
    command_failed,
)
from twin.config import Scenario
from twin.core.errors import ConfigError, TwinError


def add(sub: Any) -> None:
    """Register traction and creep-coefficient on the `twin` parser's subcommands."""
    traction = sub.add_parser(
        "traction", help="the traction-curve rig: force against creepage at the scenario's nips"
    )
    traction.set_defaults(func=_traction)
    traction.add_argument("scenario", help="a shipped scenario name or a TOML file")
    traction.add_argument("--direction", choices=("along", "across"), default="along")
    traction.add_argument(
        "--step", action="store_true",
        help="a step in creepage instead of the curve: the traction's response time against "
             "sigma / V (step.json, step.png)",
    )  # fmt: skip
    traction.add_argument("--out", type=Path, required=True)
    traction.add_argument("--force", action="store_true", help=FORCE_HELP)
    creep = sub.add_parser(
        "creep-coefficient", help="K of a rubber roller from rolling-contact theory"
    )
    creep.set_defaults(func=_creep_coefficient)
    creep.add_argument("--modulus-pa", type=float, default=5e6, help="rubber modulus E")
    creep.add_argument("--radius-m", type=float, default=0.020, help="roller (crown) radius")
    creep.add_argument("--load-n", type=float, default=2.0, help="nip force")
    creep.add_argument("--poisson", type=float, default=0.5, help="rubber Poisson ratio")
    creep.add_argument(
        "--width-m", type=float, help="a cylindrical roller's width (Carter); default crowned"
    )


def _traction(args: argparse.Namespace) -> int:
    """The rig into --out, claimed as `twin run` claims its directory (`twin.outputs.outdir`)."""
    from twin.core.errors import writing
    from twin.outputs.outdir import OutputDir
    from twin.pipeline import scenario_for

    scenario = scenario_for(args.scenario)

    with OutputDir(args.out, "traction", force=args.force) as claimed, writing(args.out):
        return _traction_rig(scenario, args.direction, claimed.staging, args.step, args.out)


def _traction_rig(scenario: Scenario, direction: str, staging: Path, step: bool,
                  out: Path) -> int:  # fmt: skip
    from twin.experiments.traction import write_step, write_traction

    if step:
        try:
            result = write_step(scenario, direction, staging)
        except TwinError as exc:
            return command_failed(exc, "traction step rig")
        print(f"  creepage step {direction}: V = {result['speed_m_s']:g} m/s, "
              f"sigma = {result['relaxation_length_m'] * 1e3:.4g} mm, "
              f"K = {result['creep_coefficient_n']:.4g} N")  # fmt: skip
        print(f"  response time {result['response_time_s'] * 1e3:.4g} ms "
              f"(sigma / V = {result['expected_response_time_s'] * 1e3:.4g} ms, "
              f"the realised law's own lag {result['solver_lag_s'] * 1e6:.3g} us)")  # fmt: skip
        print(f"  steady traction {result['steady_force_n']:.4g} N at creepage "
              f"{result['steady_creepage']:.4g}")  # fmt: skip
        print(f"  outputs in {out}/ (step.json, step.png)")
        return EXIT_OK
    try:
        result = write_traction(scenario, direction, staging)
    except TwinError as exc:
        return command_failed(exc, "traction rig")
    k, mu_n = result["creep_coefficient_n"], result["mu_n"]
    print(f"  traction {direction}: {result['creep']} creep, K = {k:.4g} N, mu N = {mu_n:.4g} N")
    print("  force [N]   creepage    F / (K creepage)   sliding")
    for p in result["points"]:
        force, xi = p["force_n"], p["creepage"]
        if force is None or xi is None:  # the nips let go: nothing steady to show
            print(f"  {'n/a':>9}   {'n/a':>9}   {'n/a':>16}   {p['sliding']}")
            continue
        ratio = force / (k * xi) if xi else math.nan
        print(f"  {force:9.4f}   {xi:9.3e}   {ratio:16.4f}   {p['sliding']}")
    print(f"  outputs in {out}/ (traction.json, traction.png)")
    return EXIT_OK


def _creep_coefficient(args: argparse.Namespace) -> int:
    from twin.core.contact_theory import Roller

    try:
        roller = Roller(args.radius_m, args.modulus_pa, args.poisson, args.width_m)
        along, across = roller.creep_coefficients_n(args.load_n)
        sigma_along, sigma_across = roller.relaxation_lengths_m(args.load_n)
    except ConfigError as exc:
        return bad_input(exc)
    kind = "crowned (point contact)" if args.width_m is None else f"{args.width_m} m wide"
    print(
        f"  roller r = {args.radius_m} m, E = {args.modulus_pa:g} Pa, {kind}, N = {args.load_n} N"
    )
    print(f"  creep_coefficient_along_n = {along:.4g}")
    print(f"  creep_coefficient_across_n = {across:.4g}")
    print(f"  relaxation_length_along_m = {sigma_along:.4g}")
    print(f"  relaxation_length_across_m = {sigma_across:.4g}")
    print(f"  (tangential stiffness of the contact patch K / sigma = {along / sigma_along:.4g} "
          f"N/m along, {across / sigma_across:.4g} N/m across)")  # fmt: skip
    return EXIT_OK
