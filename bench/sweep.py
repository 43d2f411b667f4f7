"""Benchmark: sweep throughput. Runs per second for the analytic plant and the twin with 1 and
2 local workers (parallel efficiency = rate(2) / (2 rate(1))), the pool's start (each
worker's spawn, imports and loading of numba's cached kernels, paid once a sweep) and the
efficiency past it, and the wall time of a 10,000-run analytic sweep (100 x 100 grid of
entry skew and lateral offset) on 2 workers. Each measurement starts from an empty output
directory (no resume), pool start included.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from twin.experiments.sweep import execute, parse_spec, plan


def _spec(plant: str, n_phi: int, n_x: int) -> Any:
    phis = json.dumps([round(float(v), 6) for v in np.linspace(-15, 15, n_phi)])
    xs = json.dumps([round(float(v), 6) for v in np.linspace(-0.05, 0.05, n_x)])
    return parse_spec(f"""
name = "bench"
base = "paper"
plant = "{plant}"
[[vary]]
key = "initial.phi_deg"
grid = {phis}
[[vary]]
key = "initial.x_m"
grid = {xs}
[[requirements]]
name = "never stretched"
metric = "buckle.stretched"
equals = false
""")


def _rate(plant: str, n: int, workers: int) -> float:
    spec = _spec(plant, n, 1) if plant == "mujoco" else _spec(plant, n, 10)
    runs = plan(spec)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        execute(spec, runs, Path(tmp), workers=workers)
        return len(runs) / (time.perf_counter() - start)


def _pool_start(plant: str) -> float:
    """The wall time of a sweep of two runs on two workers, less one run's time on one (in
    this process, warm): each worker's spawn, imports and first run's loading of numba's
    cached kernels, which a sweep pays once."""
    spec = _spec(plant, 2, 1)
    runs = plan(spec)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        execute(spec, runs, Path(tmp), workers=2)
        wall = time.perf_counter() - start
    with tempfile.TemporaryDirectory() as tmp:
        one = execute(spec, runs[:1], Path(tmp), workers=1)[0]["wall_s"]
    return wall - one


def bench() -> dict[str, Any]:
    out: dict[str, Any] = {}
    for plant, n in (("analytic", 40), ("mujoco", 8)):
        _rate(plant, 1, 1)  # this process warm (imports, numba's kernels): as the workers get
        r1, r2 = _rate(plant, n, 1), _rate(plant, n, 2)
        start = _pool_start(plant)
        count = n * (1 if plant == "mujoco" else 10)
        past = count / (count / r2 - start)  # the pool's rate once its workers are up
        out[plant] = {
            "runs_per_s_1": r1,
            "runs_per_s_2": r2,
            "parallel_efficiency": r2 / (2 * r1),
            "pool_start_s": start,
            "parallel_efficiency_past_start": past / (2 * r1),
        }
    spec = _spec("analytic", 100, 100)
    runs = plan(spec)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        execute(spec, runs, Path(tmp), workers=2)
        out["analytic_10000_runs_wall_s"] = time.perf_counter() - start
    out["analytic_10000_runs"] = len(runs)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    res = bench()
    for plant in ("analytic", "mujoco"):
        r = res[plant]
        print(f"  {plant:<8} {r['runs_per_s_1']:8.1f} runs/s on 1 worker, {r['runs_per_s_2']:8.1f} "
              f"on 2: parallel efficiency {r['parallel_efficiency']:.0%}; the pool's start "
              f"{r['pool_start_s']:.2f} s, the efficiency past it "
              f"{r['parallel_efficiency_past_start']:.0%}")  # fmt: skip
    print(
        f"  {res['analytic_10000_runs']} analytic runs on 2 workers: "
        f"{res['analytic_10000_runs_wall_s']:.1f} s"
    )
    if args.json:
        args.json.write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
