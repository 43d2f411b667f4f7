"""The `twin` command line: parse, build the config, call the library, print a short summary.

Exit codes: 0 ok, 1 the run failed, 2 bad input or environment (a `ConfigError`, a usage
error, a file-system error, a resource limit), 3 a requirement failed (or, for `compare`, a
signal differs beyond its tolerance), 130 interrupted (Ctrl-C of a sweep or study).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from twin.config import (
    Scenario,
    load_scenario,
    shipped_scenarios,
)
from twin.core.errors import ConfigError, TwinError, elided
from twin.core.schema import read_text
from twin.core.units import si
from twin.engine.budget import BUDGET_GIB, MAX_RUNS, MAX_STEPS
from twin.experiments.studies import STUDIES
from twin.outputs.compare import ATOL_M, ATOL_RAD, ATOL_RATE
from twin.outputs.outdir import check_output_file
from twin.outputs.progress import Bar
from twin.outputs.report import FIGURES
from twin.records.requirements import (
    VALIDITY,
    check_plant,
    judge,
    parse_requirements,
    print_verdicts,
    with_validity,
    write_junit,
)
from twin.records.summary import Summary, Verdict

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_REQUIREMENT, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


#: A run whose estimate passes this is announced before it starts.
NOTE_BYTES = 256 * 2**20
JUNIT_HELP = "write a JUnit XML report (one testcase per requirement or signal)"
FORCE_HELP = "clear --out first if it holds something else (default: refuse it)"
WRITE_INSIDE_HELP = (
    "write the output even inside a directory another twin command made (default: refuse)"
)


def _number(text: str, kind: type[int] | type[float], what: str) -> Any:
    try:
        return kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what}, got {text!r}") from None


def _tolerance(text: str) -> float:
    """A tolerance on the command line: a finite number >= 0."""
    value = _number(text, float, "a tolerance is a finite number >= 0")
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"a tolerance is a finite number >= 0, got {text!r}")
    return value


def _port(text: str) -> int:
    value = _number(text, int, "a port is 0 (a free one) to 65535")
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"a port is 0 (a free one) to 65535, got {text!r}")
    return value


def _count(text: str) -> int:
    value = _number(text, int, "a count is a whole number >= 1")
    if value < 1:
        raise argparse.ArgumentTypeError(f"a count is a whole number >= 1, got {text!r}")
    return value


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="twin", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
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
        "--figures", choices=FIGURES, default="all",
        help="PNG figures to draw: none, the paper's Figs 5-8, or those and the twin's (default)",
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
    model = sub.add_parser("model", help="the composed MuJoCo model")
    model_sub = model.add_subparsers(dest="model_command", required=True)
    export = model_sub.add_parser("export", help="write the composed MJCF of a scenario")
    export.set_defaults(func=_export)
    export.add_argument("scenario")
    export.add_argument("file", type=Path)
    sub.add_parser("scenarios", help="list the shipped scenarios").set_defaults(func=_scenarios)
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
    compare = sub.add_parser("compare", help="compare a run with a baseline run, signal by signal")
    compare.set_defaults(func=_compare)
    compare.add_argument("baseline", type=Path)
    compare.add_argument("candidate", type=Path)
    compare.add_argument("--atol-m", type=_tolerance, default=ATOL_M,
                         help=f"tolerance of x, y, delta (default {ATOL_M:g} m)")  # fmt: skip
    compare.add_argument(
        "--atol-rad",
        type=_tolerance,
        default=ATOL_RAD,
        help=f"tolerance of phi and the wheel angles (default {ATOL_RAD:g} rad)",
    )
    compare.add_argument(
        "--atol-rate",
        type=_tolerance,
        default=ATOL_RATE,
        help=f"tolerance of wheel rates and slip (default {ATOL_RATE:g} /s)",
    )
    compare.add_argument("--figure", type=Path, default=None,
                         help="the differences over time (default: compare.png beside the "
                              "--junit report; none without either)")  # fmt: skip
    compare.add_argument("--junit", type=Path, metavar="FILE", help=JUNIT_HELP)
    compare.add_argument("--force", action="store_true", help=WRITE_INSIDE_HELP)
    replay = sub.add_parser("replay", help="rebuild the Rerun recording of an MCAP archive")
    replay.set_defaults(func=_replay)
    replay.add_argument("file", type=Path)
    how = replay.add_mutually_exclusive_group(required=True)
    how.add_argument("--save", type=Path, metavar="OUT.rrd", help="write a .rrd file")
    how.add_argument("--spawn", action="store_true", help="open the native Rerun viewer")
    how.add_argument("--serve", action="store_true", help="serve it to the web viewer")
    replay.add_argument("--force", action="store_true", help=WRITE_INSIDE_HELP)
    replay.add_argument(
        "--web-port", type=_port, metavar="PORT",
        help="--serve: the web viewer's port (default 9090, or a free one)",
    )  # fmt: skip
    info = sub.add_parser("info", help="scenario, duration, channels and summary of an MCAP")
    info.set_defaults(func=_info)
    info.add_argument("file", type=Path)
    sw = sub.add_parser("sweep", help="a sweep spec: grids and random draws of a scenario")
    sw.set_defaults(func=_sweep)
    sw.add_argument("spec", type=Path, help="sweep spec TOML, or a shipped one by name (envelope)")
    sw.add_argument("--out", type=Path, required=True)
    sw.add_argument("--workers", type=int, default=2, help="local processes (default 2)")
    sw.add_argument("--force", action="store_true", help=FORCE_HELP)
    sw.add_argument("--quiet", action="store_true", help="no progress output")
    sw.add_argument("--max-runs", type=_count, default=MAX_RUNS,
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
    return parser


def _fmt(value: Any, scale: float = 1.0, unit: str = "", digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    return f"{value * scale:.{digits}g} {unit}".rstrip()


def _peak(b: Any) -> str:
    """The buckle's peak, and what a peak at t = 0 means."""
    text = f"{si(b.peak_m, 'm')} at {_fmt(b.peak_time_s, unit='s')}"
    return text + " (the initial buckle: delta never rose above it)" if b.peak_time_s == 0 else text


def print_table(summary: Summary) -> None:
    b, st, fe = summary.buckle, summary.settling_time_s, summary.final_error
    rows = [
        ("scenario / plant", f"{summary.scenario} / {summary.plant}"),
        ("simulated", _fmt(summary.duration_s, unit="s")),
        ("peak buckle", _peak(b)),
        ("min buckle (t > 0)", si(b.min_m, "m")),
        ("stretched", str(b.stretched)),
        ("settling x, y, phi, delta",
         ", ".join(si(v, "s") for v in (st.x, st.y, st.phi, st.delta))),
        ("final error x, y", f"{si(fe.x_m, 'm')}, {si(fe.y_m, 'm')}"),
        ("final error phi, delta", f"{si(fe.phi_rad, 'rad')}, {si(fe.delta_m, 'm')}"),
        ("peak steer 1, 2",
         ", ".join(_fmt(math.degrees(v), unit="deg") for v in summary.steer_peak_rad)),
        ("valid", str(summary.valid)),
        *_twin_rows(summary),
        ("loop wall time", _fmt(summary.wall_time_s, unit="s", digits=3)),
    ]  # fmt: skip
    width = max(len(k) for k, _ in rows)
    for key, value in rows:
        print(f"  {key:<{width}}  {value}")
    for warning in summary.warnings:
        print(f"  warning: {warning}")


def _bad_input(exc: Exception) -> int:
    """Bad input's one line (a message quoting a huge value elided) and exit code 2."""
    print(f"twin: bad input: {elided(str(exc), 600)}", file=sys.stderr)
    return EXIT_BAD_INPUT


def _failed(exc: TwinError, what: str) -> int:
    """The message and exit code of a command that raised: 2 for bad input, else 1."""
    if isinstance(exc, ConfigError):
        return _bad_input(exc)
    print(f"twin: {what} failed: {exc}", file=sys.stderr)
    return EXIT_FAILED


def _export(args: argparse.Namespace) -> int:
    from twin.pipeline import scenario_for
    from twin.plants.mujoco.plant import export_xml

    scenario, path = scenario_for(args.scenario), args.file
    try:
        export_xml(scenario, path)
    except TwinError as exc:
        return _failed(exc, "export")
    print(f"wrote {path} (the composed model of scenario {scenario.name!r})")
    return EXIT_OK


def _twin_rows(summary: Summary) -> list[tuple[str, str]]:
    if summary.slip is None or summary.model_divergence is None:
        return []
    s1, s2 = summary.slip["nip1"], summary.slip["nip2"]
    div, res = summary.model_divergence, summary.slip_reconstruction_residual
    creep, start = summary.creep or {}, summary.traction_at_start
    law = (f"physical, K {_fmt(creep.get('coefficient_along_n'))} / "
           f"{_fmt(creep.get('coefficient_across_n'))} N" if creep.get("mode") == "physical"
           else "solver (MuJoCo's own friction)")  # fmt: skip
    return [
        ("nip creep", law),
        ("traction at t = 0",
         f"{_fmt(start.fraction_of_cone if start else None, 100, '%')} of mu N"),
        ("max slip ratio 1, 2", f"{_fmt(s1.max_ratio)}, {_fmt(s2.max_ratio)}"),
        ("sliding 1, 2", f"{s1.sliding_fraction:.1%}, {s2.sliding_fraction:.1%}"),
        ("twin - no-slip x, phi", f"{si(div.x_m, 'm')}, {si(div.phi_rad, 'rad')}"),
        ("twin - no-slip delta", si(div.delta_m, "m")),
        ("unexplained by slip x, delta",
         f"{si(res.x_m if res else None, 'm')}, {si(res.delta_m if res else None, 'm')}"),
        ("real-time factor", _fmt(summary.real_time_factor, digits=3)),
    ]  # fmt: skip


def _replay(args: argparse.Namespace) -> int:
    from twin.outputs.recording import RecordingError, read_recording
    from twin.outputs.rerun_view import serve, write_rrd

    if args.save is not None:
        check_output_file(args.save, "--save", inputs=[args.file], force=args.force)
    try:
        recording = read_recording(args.file)
    except RecordingError as exc:
        return _bad_input(exc)
    try:
        recording.check_replayable()
    except RecordingError as exc:
        return _bad_input(exc)
    if not recording.complete:
        print(f"twin: {args.file} is incomplete ({recording.error}); replaying what it holds",
              file=sys.stderr)  # fmt: skip
    if args.serve:
        viewer, stream = serve(recording, args.web_port)
        print(f"serving {args.file} to the web viewer: open {viewer} in a browser on this "
              "machine; Ctrl-C to stop", flush=True)  # fmt: skip
        with contextlib.suppress(KeyboardInterrupt):  # Ctrl-C is how a user stops serving
            while True:  # the relay lives as long as `stream`
                signal.pause()
        stream.disconnect()
        return EXIT_OK
    if args.spawn:
        if sys.platform.startswith("linux") and not (
            os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        ):
            raise ConfigError(
                "replay --spawn opens the native viewer, which needs a display (neither DISPLAY "
                "nor WAYLAND_DISPLAY is set); use --serve for the web viewer, or --save FILE.rrd"
            )
        write_rrd(recording, None, sink="spawn")
        return EXIT_OK
    try:
        write_rrd(recording, args.save)
    except RecordingError as exc:
        return _bad_input(exc)
    print(f"wrote {args.save}")
    return EXIT_OK


def _workers(requested: int, ray: str | None) -> int:
    """--workers checked, and capped at this machine's cores (more processes than cores only
    contend for them) unless the work goes to a Ray cluster."""
    if requested < 1:
        raise ConfigError(f"--workers must be >= 1, got {requested}")
    cores = os.cpu_count() or 1
    if ray is None and requested > cores:
        print(f"twin: warning: --workers {requested} capped at this machine's {cores} cores",
              file=sys.stderr)  # fmt: skip
        return cores
    return requested


def _study(args: argparse.Namespace) -> int:
    workers = _workers(args.workers, args.ray)
    study = STUDIES[args.study]
    start = time.perf_counter()
    rows = study.run(
        args.out, quick=args.quick, workers=workers, progress=Bar("cases", args.quiet),
        families=args.family, ray_address=args.ray, force=args.force,
    )  # fmt: skip
    print(f"  {len(rows)} cases in {time.perf_counter() - start:.0f} s: {study.headline(rows)}")
    print(f"  report: {args.out / 'report.md'}")
    return EXIT_OK


def _sweep(args: argparse.Namespace) -> int:
    from twin.experiments.sweep import parse_spec, sweep

    shipped = Path(__file__).resolve().parent / "sweeps" / f"{args.spec}.toml"
    if not args.spec.is_file() and shipped.is_file():
        args.spec = shipped  # a shipped spec by name, e.g. `twin sweep envelope`
    if not args.spec.is_file():
        raise ConfigError(f"sweep spec {str(args.spec)!r} does not exist")
    workers = _workers(args.workers, args.ray)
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


#: `twin sweep --fail-on`: which runs fail the command.
FAIL_ON = ("error", "requirements", "never")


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


def _info(args: argparse.Namespace) -> int:
    from twin.outputs.recording import RecordingError, read_recording

    path = args.file
    try:
        rec = read_recording(path)
    except RecordingError as exc:
        return _bad_input(exc)
    toml = rec.metadata.get("scenario", {}).get("toml", "")
    name = next((ln.split("=", 1)[1].strip().strip('"') for ln in toml.splitlines()
                 if ln.startswith("name")), "?")  # fmt: skip
    times = [t for ts in rec.times_ns.values() for t in ts]
    run = rec.metadata.get("run", {})
    if rec.foreign:
        print(f"  file        {path}  (not a recording of the twin: no nipstwin run metadata)")
        for topic, msgs in rec.messages.items():
            print(f"    {topic:<16} {len(msgs):>7} messages")
        return EXIT_OK
    print(f"  file        {path}{'' if rec.complete else f'  (incomplete: {rec.error})'}")
    print(f"  scenario    {name}   plant {run.get('plant', '?')}   sheet {run.get('sheet', '?')}")
    print(f"  duration    {max(times) * 1e-9 if times else 0.0:.6g} s simulated")
    print(f"  versions    {rec.metadata.get('versions', {})}")
    print("  channels")
    for topic, msgs in rec.messages.items():
        print(f"    {topic:<16} {len(msgs):>7} messages")
    summary = rec.summary
    if summary is None:
        print("  summary     (none: the run did not finish)")
    else:
        print_table(summary)
    return EXIT_OK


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
            return _failed(exc, "traction step rig")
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
        return _failed(exc, "traction rig")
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
        return _bad_input(exc)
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


def _main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    return int(args.func(args))  # each subcommand's own function (`set_defaults(func=...)`)


def _scenarios(args: argparse.Namespace) -> int:
    print("\n".join(shipped_scenarios()))
    return EXIT_OK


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
    return _requirements_exit(verdicts)


def _requirements_exit(verdicts: tuple[Verdict, ...]) -> int:
    """3 when a verdict failed (a requirement, or the run's validity), else 0."""
    requirements = [v for v in verdicts if v.name != VALIDITY]
    failed = [v.name for v in requirements if not v.passed]
    if failed:
        print(f"twin: {len(failed)} of {len(requirements)} requirements failed: {failed}",
              file=sys.stderr)  # fmt: skip
    invalid = [v.reason for v in verdicts if v.name == VALIDITY and not v.passed]
    for reason in invalid:
        print(f"twin: the run is not valid: {reason}", file=sys.stderr)
    return EXIT_REQUIREMENT if failed or invalid else EXIT_OK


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
    return _requirements_exit(verdicts)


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


def main(argv: Sequence[str] | None = None) -> int:
    """The command line, with every failure a one-line message and an exit code: 2 bad input
    or environment (a file-system error, a resource limit), 130 interrupted, 1 a run that
    failed; never a traceback for any of these."""
    try:
        return _main(argv)
    except ConfigError as exc:
        return _bad_input(exc)
    except KeyboardInterrupt:
        print("twin: interrupted (what was finished is kept; a sweep or study resumes where "
              "it stopped when run again into the same directory)", file=sys.stderr)  # fmt: skip
        return EXIT_INTERRUPTED
    except OSError as exc:
        where = f" {exc.filename!r}" if exc.filename else ""
        print(f"twin: file-system error{where}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except MemoryError:
        print("twin: out of memory: the work does not fit this machine (shorten duration_s, "
              "lengthen simulation.control_period_s, or use a larger one)",
              file=sys.stderr)  # fmt: skip
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
