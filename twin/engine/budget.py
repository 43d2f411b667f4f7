"""Bounded work: a run's or a sweep's size estimated before it starts, refused past a budget.

A run keeps every sample in memory (the trajectory, the rows the recording is built from) and
writes each to disk several times (MCAP, .rrd, npz). The per-sample costs below were measured on
the paper scenario (0.4 s, 2001 samples): on disk 1.45 kB a sample for the analytic plant
(MCAP 442 B, .rrd 728 B, npz 264 B) and 2.9 kB for the twin (1070 B, 1312 B, 477 B plus
twin.npz); in memory about 3 kB a sample for the twin (1.5 GB for 100 s measured) and, with the
recording read back for the .rrd, about as much for the analytic plant. The estimates round
these up; `--budget-gib` and `--max-steps` raise the budgets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from twin.config import Scenario
from twin.core.errors import ConfigError

#: Bytes per sample (estimates: the measured costs above, rounded up).
DISK_PER_SAMPLE = {"analytic": 1_600, "mujoco": 3_200}
MEMORY_PER_SAMPLE = {"analytic": 4_000, "mujoco": 4_000}
#: Default budgets: memory and disk of one run (GiB), integration steps of one run, runs of a
#: sweep.
BUDGET_GIB = 2.0
MAX_STEPS = 200_000_000
MAX_RUNS = 1_000_000


@dataclass(frozen=True)
class Estimate:
    samples: int
    steps: int  # integration steps (RK4 substeps, or MuJoCo steps)
    memory_bytes: int
    disk_bytes: int

    def describe(self) -> str:
        return (
            f"{self.samples:,} samples, {self.steps:,} integration steps, about "
            f"{self.memory_bytes / 2**30:.2f} GiB of memory and {self.disk_bytes / 2**30:.2f} "
            f"GiB of outputs"
        )


def estimate_run(scenario: Scenario, plant: str) -> Estimate:
    """The size of a run of `scenario` on `plant`, from its durations and steps alone."""
    period = scenario.simulation.control_period_s
    if plant == "analytic" and scenario.analytic.loop == "continuous":
        step = scenario.analytic.step_s
        samples = steps = math.ceil(scenario.duration_s / step) + 1
    else:
        samples = math.ceil(scenario.duration_s / period) + 1
        step = scenario.analytic.step_s if plant == "analytic" else scenario.simulation.timestep_s
        steps = samples * max(1, math.ceil(period / step))
    return Estimate(
        samples=samples,
        steps=steps,
        memory_bytes=samples * MEMORY_PER_SAMPLE[plant],
        disk_bytes=samples * DISK_PER_SAMPLE[plant],
    )


def check_run(scenario: Scenario, plant: str, budget_gib: float = BUDGET_GIB,
              max_steps: int = MAX_STEPS) -> Estimate:  # fmt: skip
    """The run's estimate, or `ConfigError` naming it and the flag that raises the budget."""
    if not (budget_gib > 0 and max_steps > 0):
        raise ConfigError(
            f"--budget-gib and --max-steps must be > 0, got {budget_gib!r}, {max_steps!r}"
        )
    est = estimate_run(scenario, plant)
    budget = budget_gib * 2**30
    what = f"scenario {scenario.name!r} on the {plant} plant: {est.describe()}"
    if est.memory_bytes > budget or est.disk_bytes > budget:
        raise ConfigError(
            f"{what}, beyond the budget of {budget_gib:g} GiB; shorten duration_s or lengthen "
            f"simulation.control_period_s, or raise the budget with --budget-gib"
        )
    if est.steps > max_steps:
        raise ConfigError(
            f"{what}, beyond the budget of {max_steps:,} steps; lengthen the step "
            f"(analytic.step_s, simulation.timestep_s) or raise it with --max-steps"
        )
    return est


def check_runs(count: int, max_runs: int = MAX_RUNS) -> None:
    """A sweep's run count against its budget (checked before its plan is built)."""
    if count > max_runs:
        raise ConfigError(
            f"the sweep would make {count:,} runs, beyond the budget of {max_runs:,}; reduce "
            f"samples or the grids, or raise the budget with --max-runs"
        )
