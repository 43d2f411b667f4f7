"""Benchmark: the paper scenario's closed-loop analytic run against scipy's BDF.

Both integrate the same right-hand side (`ClosedLoop.rhs`, 18 states, compiled) in the
same process; the baseline is ``solve_ivp(method="BDF", rtol=1e-9)`` with ``atol=1e-12``
(scipy's default atol of 1e-6 would be larger than the 5 um buckle it must resolve), sampled
on the same grid, so the headline figures are computed by the same code. Timings are the
median of several repeats. Prints a table; ``--json FILE`` also writes the numbers.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
from pathlib import Path
from typing import Any

from scipy.integrate import solve_ivp

from controllers.paper import PaperController
from twin.config import load_scenario, parse_scenario, with_overrides
from twin.core.schema import to_builtins
from twin.engine.closed_loop import ClosedLoop, closed_loop_initial_state
from twin.engine.guard import build_controller
from twin.engine.loop import run_analytic, trajectory_from_states
from twin.plants.analytic import AnalyticPlant
from twin.records.summary import summarise
from twin.records.trajectory import Trajectory


def headline(tr: Trajectory) -> dict[str, float]:
    s = summarise(tr)
    settling = to_builtins(s.settling_time_s)
    return {
        "peak_delta_m": s.buckle.peak_m,
        **{f"settling_{k}_s": math.nan if v is None else v for k, v in settling.items()},
    }


def _median_time(fn: Any, repeats: int) -> tuple[float, Any]:
    times, out = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), out


def bench(repeats: int = 5) -> dict[str, Any]:
    # The paper's own simulation (continuous time), which BDF integrates too.
    paper = load_scenario("paper")
    scenario = parse_scenario(with_overrides(paper.source_text, {"analytic.loop": "continuous"}))
    ctl = build_controller(scenario)
    assert isinstance(ctl, PaperController)  # the continuous loop is the paper's law's
    plant = AnalyticPlant(scenario.model())
    x0 = closed_loop_initial_state(scenario, plant, ctl)
    rhs = ClosedLoop(ctl).rhs

    rhs(0.0, x0)  # compile (or load from numba's cache) before timing: not part of a run
    run_analytic(scenario)
    t_ours, result = _median_time(lambda: run_analytic(scenario), repeats)
    grid = result.trajectory.time_s

    def baseline() -> Any:
        return solve_ivp(
            rhs, (0.0, scenario.duration_s), x0, method="BDF", rtol=1e-9, atol=1e-12, t_eval=grid
        )

    t_bdf, sol = _median_time(baseline, max(3, repeats // 2))
    ours = headline(result.trajectory)
    ref = headline(trajectory_from_states(ctl, sol.t, sol.y.T))
    agree = {
        k: (math.inf if ours[k] == ref[k] else -math.log10(abs(ours[k] - ref[k]) / abs(ref[k])))
        for k in ours
    }
    return {
        "scenario": scenario.name,
        "ours": {"method": "RK4", "step_s": scenario.analytic.step_s, "wall_s": t_ours,
                 "rhs_evaluations": 4 * (len(grid) - 1), "figures": ours},
        "baseline": {"method": "solve_ivp BDF rtol=1e-9 atol=1e-12", "wall_s": t_bdf,
                     "rhs_evaluations": int(sol.nfev), "figures": ref},
        "speedup": t_bdf / t_ours,
        "agreement_significant_figures": agree,
        "min_agreement_significant_figures": min(agree.values()),
    }  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    res = bench(args.repeats)
    print(f"paper scenario, closed-loop analytic run (median of {args.repeats})")
    print(
        f"  ours      {res['ours']['method']} h={res['ours']['step_s']:g} s: "
        f"{res['ours']['wall_s'] * 1e3:8.1f} ms  ({res['ours']['rhs_evaluations']} rhs evals)"
    )
    print(
        f"  baseline  {res['baseline']['method']}: {res['baseline']['wall_s'] * 1e3:8.1f} ms  "
        f"({res['baseline']['rhs_evaluations']} rhs evals)"
    )
    print(f"  speed-up  {res['speedup']:.2f}x   (target >= 4x)")
    print(f"  {'figure':<18}{'ours':>18}{'baseline':>18}{'sig. figs':>11}")
    for key, value in res["ours"]["figures"].items():
        print(f"  {key:<18}{value:>18.10g}{res['baseline']['figures'][key]:>18.10g}"
              f"{res['agreement_significant_figures'][key]:>11.1f}")  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
