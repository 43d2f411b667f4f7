"""Benchmark: the MuJoCo twin's real-time factor on the paper scenario, against the raw
stepping rate of the same model without Python in the loop (`mujoco.rollout`), measured in
the same run, on one core.

- twin: `run_mujoco(paper)`: the controller, the servo targets, the measurement of the sheet
  and the nips, the analytic side-by-side and the recording, every control period.
- reference: the same run on the reference path (`run_mujoco(fast=False)`, Python).
- physics in the loop: the time the loop spends inside MuJoCo's calls (mj_step1, mj_step2) on
  its own trajectory, timed with its periods stepped from Python: the floor a loop with no work
  of its own has.
- raw: the same model from the same initial state, the same number of physics steps, its
  controls held at their t = 0 values (no controller), stepped by `mujoco.rollout`.
- solver: the twin on MuJoCo's own soft friction (no creep-law update per physics step).
- shell: `run_mujoco` with the flexcomp shell sheet (solver creep, discrete integrator: the
  only contact it runs with), once (it is ~25x slower).

Loop overhead = twin wall time / raw wall time. Prints a table; `--json FILE` writes it.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from mujoco import rollout

from twin.config import Scenario, load_scenario, parse_scenario, with_overrides
from twin.engine.loop import run_mujoco
from twin.plants.mujoco.plant import MujocoPlant


def _raw_stepping(repeats: int) -> tuple[float, int]:
    scenario = load_scenario("paper")
    plant = MujocoPlant(scenario)
    model, data = plant.model, plant.data
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    n_steps = round(scenario.duration_s / model.opt.timestep)
    control = np.tile(data.ctrl.copy(), (1, n_steps, 1))
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        rollout.rollout(model, mujoco.MjData(model), state[None], control)
        times.append(time.perf_counter() - start)
    return statistics.median(times), n_steps


def physics_in_loop(scenario: Scenario) -> tuple[float, float]:
    """(seconds inside MuJoCo's physics calls, the loop's wall time) of one fast-path run with
    its periods stepped from Python (`CompiledTwin.step_from_python`, bit-for-bit the run the
    compiled periods make), each call timed: what the loop would take with no work of its
    own, on the trajectory it really follows."""
    import twin.plants.mujoco.compiled as fast

    real, spent = fast.mujoco, [0.0]
    compiled_step = fast.CompiledTwin.step
    timed = {"mj_step1", "mj_step2", "mj_referenceConstraint"}

    class Timed:
        def __getattr__(self, name: str) -> Any:
            function = getattr(real, name)
            if name not in timed:
                return function

            def call(*args: Any) -> Any:
                start = time.perf_counter()
                out = function(*args)
                spent[0] += time.perf_counter() - start
                return out

            return call

    fast.mujoco = Timed()
    fast.CompiledTwin.step = fast.CompiledTwin.step_from_python  # type: ignore[method-assign]
    try:
        result = run_mujoco(scenario)
    finally:
        fast.mujoco = real
        fast.CompiledTwin.step = compiled_step  # type: ignore[method-assign]
    return spent[0], result.wall_time_s


def _variant(scenario: Scenario, overrides: dict[str, Any]) -> Scenario:
    return parse_scenario(with_overrides(scenario.source_text, overrides))


def bench(repeats: int = 3) -> dict[str, Any]:
    scenario = load_scenario("paper")
    runs = [run_mujoco(scenario) for _ in range(repeats)]
    twin_wall = statistics.median(r.wall_time_s for r in runs)
    reference_wall = statistics.median(
        run_mujoco(scenario, fast=False).wall_time_s for _ in range(repeats)
    )
    physics = [physics_in_loop(scenario) for _ in range(repeats)]
    physics_s = statistics.median(p[0] for p in physics)
    raw_wall, n_steps = _raw_stepping(repeats)
    simulated = scenario.duration_s
    solver = _variant(scenario, {"contact.creep": "solver"})
    solver_wall = statistics.median(run_mujoco(solver).wall_time_s for _ in range(repeats))
    shell = _variant(
        scenario,
        {"sheet.kind": "shell", "contact.creep": "solver", "simulation.integrator": "discrete"},
    )
    shell_wall = run_mujoco(shell).wall_time_s
    return {
        "scenario": scenario.name,
        "sheet": scenario.sheet.kind.value,
        "timestep_s": scenario.simulation.timestep_s,
        "control_period_s": scenario.simulation.control_period_s,
        "physics_steps": n_steps,
        "twin_wall_s": twin_wall,
        "twin_real_time_factor": simulated / twin_wall,
        "raw_wall_s": raw_wall,
        "raw_real_time_factor": simulated / raw_wall,
        "raw_us_per_step": raw_wall / n_steps * 1e6,
        "loop_overhead": twin_wall / raw_wall,
        "reference_wall_s": reference_wall,
        "fast_path_speedup": reference_wall / twin_wall,
        "physics_in_loop_s": physics_s,
        "physics_in_loop_over_raw": physics_s / raw_wall,
        "solver_creep_wall_s": solver_wall,
        "creep_law_cost": twin_wall / solver_wall,
        "shell_wall_s": shell_wall,
        "shell_real_time_factor": simulated / shell_wall,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    res = bench(args.repeats)
    print(
        f"paper scenario on the MuJoCo twin ({res['sheet']} sheet, h = {res['timestep_s']:g} s, "
        f"control every {res['control_period_s']:g} s), median of {args.repeats}"
    )
    print(
        f"  twin (controller + measurement): {res['twin_wall_s']:.3f} s wall, "
        f"real-time factor {res['twin_real_time_factor']:.2f}   (target >= 5)"
    )
    print(
        f"  raw stepping (mujoco.rollout):   {res['raw_wall_s']:.3f} s wall, "
        f"real-time factor {res['raw_real_time_factor']:.2f}, {res['raw_us_per_step']:.1f} us/step"
    )
    print(f"  loop overhead: {res['loop_overhead']:.2f}x raw stepping")
    print(
        f"  physics (MuJoCo's calls on its trajectory, timed through the bindings, from above): "
        f"{res['physics_in_loop_s']:.3f} s, {res['physics_in_loop_over_raw']:.2f}x raw stepping"
    )
    print(
        f"  reference path (Python, fast=False): {res['reference_wall_s']:.3f} s: the fast path "
        f"is {res['fast_path_speedup']:.1f}x faster"
    )
    print(f"  the creep law's per-step update: {res['creep_law_cost']:.2f}x the solver-creep twin")
    print(f"  shell sheet (controller + measurement): {res['shell_wall_s']:.1f} s wall, "
          f"real-time factor {res['shell_real_time_factor']:.3f}")  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
