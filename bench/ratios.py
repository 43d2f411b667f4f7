"""Benchmark: the four performance ratios of the twin, each measured against its own baseline
in the same run (absolute times depend on the machine; the ratios are what is tracked).

1. loop / raw: the twin's closed loop on the paper scenario (`run_mujoco`, the fast path, no
   recording) against `mujoco.rollout` of the same model for the same physics steps (controls
   held at their t = 0 values: the physics alone). Target <= 1.3. Printed beside it: the time
   the loop spends inside MuJoCo's own calls on its own trajectory, the floor of the ratio.
2. recording overhead: the same loop with the MCAP recorder against without. Target <= 5 %.
3. command / loop: the whole `twin run paper --plant mujoco` (a fresh process: imports,
   building, settling, the loop, the outputs, exit) against the loop's own wall time, as the
   command's summary reports it. Target <= 2. Also with `--figures none`.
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

TARGETS = {"loop_over_raw": 1.3, "recording_overhead": 0.05, "command_over_loop": 2.0,
           "sweep_overhead_over_integration": 0.5}  # fmt: skip


def _loop_and_recording(repeats: int) -> dict[str, float]:
    from bench.recording import bench as recording
    from bench.twin import _raw_stepping, physics_in_loop
    from twin.config import load_scenario

    rec = recording(15)  # paired runs: the overhead is a few percent of a drifting machine
    raw, _ = _raw_stepping(repeats)
    timed = [physics_in_loop(load_scenario("paper")) for _ in range(repeats)]
    physics = statistics.median(t[0] for t in timed)
    loop = statistics.median(t[1] for t in timed)
    return {
        "loop_s": loop,
        "raw_s": raw,
        "loop_over_raw": loop / raw,
        "physics_in_loop_s": physics,
        "physics_in_loop_over_raw": physics / raw,
        "recording_overhead": rec["recording_overhead"],
        "idle_fork_overhead": rec["idle_fork_overhead"],
    }


def _command(repeats: int, figures: str = "all") -> dict[str, float]:
    walls, loops = [], []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            done = subprocess.run(
                [sys.executable, "-m", "twin.cli", "run", "paper", "--plant", "mujoco",
                 "--out", str(Path(tmp) / "out"), "--quiet", "--figures", figures],
                capture_output=True, text=True, check=False,
            )  # fmt: skip
            walls.append(time.perf_counter() - start)
            if done.returncode not in (0, 3):
                raise RuntimeError(f"twin run failed: {done.stderr}")
            summary = json.loads((Path(tmp) / "out" / "summary.json").read_text())
            loops.append(summary["wall_time_s"])
    wall, loop = statistics.median(walls), statistics.median(loops)
    suffix = "" if figures == "all" else f"_figures_{figures}"
    return {f"command{suffix}_s": wall, f"command{suffix}_loop_s": loop,
            f"command{suffix}_over_loop": wall / loop}  # fmt: skip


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
    return {**_loop_and_recording(repeats), **_command(repeats), **_command(repeats, "none"),
            **_sweep(sweep_runs)}  # fmt: skip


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
        f"  MuJoCo's own calls inside the loop: {res['physics_in_loop_s']:.3f} s, "
        f"{res['physics_in_loop_over_raw']:.2f}x the rollout (the loop's floor)"
    )
    print(
        f"  the loop beside an idle fork of its own process: {res['idle_fork_overhead']:.1%} "
        "(what the writer server saves: its writers are not forks of the twin)"
    )
    print(
        f"  command with --figures none: {res['command_figures_none_s']:.2f} s, "
        f"{res['command_figures_none_over_loop']:.2f}x its loop"
    )
    if args.json:
        args.json.write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
