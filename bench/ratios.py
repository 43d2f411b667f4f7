"""Benchmark: the four performance ratios of the twin, each measured against its own baseline
in the same run (absolute times depend on the machine; the ratios are what is tracked).

1. loop / raw: the twin's closed loop on the paper scenario (`run_mujoco`, the fast path, no
   recording) against `mujoco.rollout` of the same model for the same physics steps (controls
   held at their t = 0 values: the physics alone). Target <= 1.5 (issue 27; an earlier round
   asked 1.3). Printed beside it: the time the loop spends inside MuJoCo's own calls on its own
   trajectory, the floor of the ratio.
2. recording overhead: the same loop with the MCAP recorder against without. Target <= 5 %.
3. the command: the whole `twin run paper --plant mujoco --out DIR` (a fresh process:
   imports, building, settling, the loop, the outputs and the replay, exit), its default (no
   figures). Targets: at most 1.5 s, and at most its loop + 1.5 s (the loop's own wall time, as
   the command's summary reports it). Beside it the floor, a fresh interpreter that imports
   what every twin run needs and exits (`FLOOR`), and the command with `--figures all` (what
   `make run` asks for), measured in turn with it; command / loop is reported (target <= 2).
4. sweep overhead / integration: an analytic sweep's wall time per run on one worker, less
   the run's own integration time, against that integration time. Target <= 0.5.

Run with `make bench` (or `python -m bench.ratios [--json FILE]`).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

TARGETS = {"loop_over_raw": 1.5, "recording_overhead": 0.05, "command_over_loop": 2.0,
           "command_s": 1.5, "command_fixed_s": 1.5,
           "sweep_overhead_over_integration": 0.5}  # fmt: skip
#: The command's floor: an interpreter importing what every twin run needs (the command line,
#: numpy, MuJoCo, numba), then exiting.
FLOOR = "import numpy, mujoco, numba, twin.cli"


def _loop_and_recording(repeats: int) -> dict[str, float]:
    from bench.recording import bench as recording
    from bench.twin import _raw_stepping, physics_in_loop
    from twin.config import load_scenario
    from twin.engine.loop import run_mujoco

    rec = recording(15)  # paired runs: the overhead is a few percent of a drifting machine
    paper = load_scenario("paper")
    raws, loops, physics_s = [], [], []
    for _ in range(repeats):  # in turn: the machine's drift reaches all three alike
        raws.append(_raw_stepping(1)[0])
        loops.append(run_mujoco(paper).wall_time_s)
        physics_s.append(physics_in_loop(paper)[0])
    raw, loop = statistics.median(raws), statistics.median(loops)
    physics = statistics.median(physics_s)
    return {
        "loop_s": loop,
        "raw_s": raw,
        "loop_over_raw": loop / raw,
        "physics_in_loop_s": physics,
        "physics_in_loop_over_raw": physics / raw,
        "recording_overhead": rec["recording_overhead"],
        "idle_fork_overhead": rec["idle_fork_overhead"],
    }


def _timed(argv: list[str]) -> float:
    start = time.perf_counter()
    done = subprocess.run(argv, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    if done.returncode not in (0, 3):
        raise RuntimeError(f"{argv[1:]} failed: {done.stderr}")
    return wall


def _command(repeats: int) -> dict[str, float]:
    """The command (default, and with every figure) and its floor, taken in turn so that
    the machine's drift reaches them alike; medians."""
    walls: dict[str, list[float]] = {"floor": [], "command": [], "all": []}
    loops = []
    for _ in range(repeats):
        walls["floor"].append(_timed([sys.executable, "-c", FLOOR]))
        for key, extra in (("command", []), ("all", ["--figures", "all"])):
            with tempfile.TemporaryDirectory() as tmp:
                out = Path(tmp) / "out"
                walls[key].append(_timed([sys.executable, "-m", "twin.cli", "run", "paper",
                                          "--plant", "mujoco", "--out", str(out), "--quiet",
                                          *extra]))  # fmt: skip
                if key == "command":
                    loops.append(json.loads((out / "summary.json").read_text())["wall_time_s"])
    wall, loop = statistics.median(walls["command"]), statistics.median(loops)
    return {"command_s": wall, "command_loop_s": loop, "command_over_loop": wall / loop,
            "command_fixed_s": wall - loop, "command_floor_s": statistics.median(walls["floor"]),
            "command_figures_all_s": statistics.median(walls["all"])}  # fmt: skip


def _sweep(n: int) -> dict[str, float]:
    from twin.config import load_scenario, scenario_with_overrides
    from twin.engine.loop import run_analytic
    from twin.experiments.sweep import execute, parse_spec, plan

    spec = parse_spec(
        'name = "bench"\nbase = "paper"\nseed = 1\n'
        f'samples = {n}\n[[vary]]\nkey = "initial.x_m"\ndistribution = "uniform"\n'
        "low = -0.01\nhigh = 0.01\n"
    )
    runs = plan(spec)
    base = load_scenario("paper").source_text
    run_analytic(scenario_with_overrides(base, runs[0], "warm-up"))  # compile, cache
    integration = statistics.median(
        run_analytic(scenario_with_overrides(base, p, "bench")).wall_time_s for p in runs[:50]
    )
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        execute(spec, runs, Path(tmp), workers=1)
        per_run = (time.perf_counter() - start) / len(runs)
    return {
        "sweep_per_run_s": per_run,
        "integration_s": integration,
        "sweep_overhead_over_integration": (per_run - integration) / integration,
    }


def bench(repeats: int = 3, sweep_runs: int = 400) -> dict[str, Any]:
    return {**_loop_and_recording(repeats), **_command(max(repeats, 5)), **_sweep(sweep_runs)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    res = bench()
    print("ratios (each against its baseline in this run; target in brackets):")
    lines = [
        ("loop / raw mujoco.rollout", "loop_over_raw",
         f"{res['loop_s']:.3f} s / {res['raw_s']:.3f} s"),
        ("recording overhead", "recording_overhead", "MCAP recorder on the loop"),
        ("command / loop", "command_over_loop",
         f"{res['command_s']:.2f} s / {res['command_loop_s']:.2f} s"),
        ("command [s]", "command_s", "`twin run paper --plant mujoco --out DIR`"),
        ("command - loop [s]", "command_fixed_s", "what the command costs besides its loop"),
        ("sweep overhead / integration", "sweep_overhead_over_integration",
         f"{res['sweep_per_run_s'] * 1e3:.2f} ms a run, {res['integration_s'] * 1e3:.2f} ms "
         "integrating"),
    ]  # fmt: skip
    for label, key, detail in lines:
        value, target = res[key], TARGETS[key]
        verdict = "at target" if value <= target else "above target"
        print(f"  {label:<30} {value:7.3f}  (<= {target:g}: {verdict}; {detail})")
    print("what bounds them:")
    print(
        f"  MuJoCo's calls on the loop's trajectory, each through the bindings and timed from "
        f"Python: {res['physics_in_loop_s']:.3f} s, {res['physics_in_loop_over_raw']:.2f}x the "
        "rollout (the loop's floor, from above: the loop calls them directly)"
    )
    print(
        f"  the loop beside an idle fork of its own process: {res['idle_fork_overhead']:.1%} "
        "(what the writer server saves: its writers are not forks of the twin)"
    )
    print(
        f"  the command's floor (an interpreter importing {FLOOR.removeprefix('import ')}): "
        f"{res['command_floor_s']:.2f} s; the command with --figures all (make run's): "
        f"{res['command_figures_all_s']:.2f} s"
    )
    if args.json:
        args.json.write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
