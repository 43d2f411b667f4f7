"""Compile the twin's numba kernels into their on-disk cache: `python -m twin.engine.warm` (`make
setup` runs it). numba compiles a kernel the first time a process calls it and keeps the
result beside the module; without this, the first run after an install (or after a kernel's
source changed) spends about 30 s compiling: the twin's compiled backend about 20 s, the analytic
loops about 7 s. Later processes load the cache (about 0.5 s).

It also compiles the project's Python sources to bytecode (`compileall`), so that no command
compiles a module it has not imported before (0.13-0.16 s a command where no .pyc had been
written, measured)."""

from __future__ import annotations

import compileall
import time
from pathlib import Path

from twin.config import load_scenario, scenario_with_overrides
from twin.engine.loop import run_analytic, run_mujoco


def main() -> None:
    start = time.perf_counter()
    root = Path(__file__).resolve().parents[2]
    for package in ("twin", "controllers"):
        if (root / package).is_dir():
            compileall.compile_dir(root / package, quiet=1)
    base = load_scenario("paper").source_text
    short = {"duration_s": 0.002}
    run_mujoco(scenario_with_overrides(base, short, "warm"))  # the compiled backend's kernels
    run_analytic(scenario_with_overrides(base, short, "warm"))  # the sampled loop
    run_analytic(scenario_with_overrides(base, {**short, "analytic.loop": "continuous"}, "warm"))
    print(f"twin: numba's kernels compiled and cached ({time.perf_counter() - start:.1f} s)")


if __name__ == "__main__":
    main()
