"""Benchmark: the cost of recording. The paper scenario on the twin, without and with the
MCAP recorder streaming every sample (same process, each recorded run between two bare ones,
the median of the pairs), beside it the same loop with an idle forked process (what any
forked writer costs: the fork and the copy-on-write faults it causes), the MCAP-to-Rerun
conversion, and the files' sizes per simulated second.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from twin.config import load_scenario
from twin.engine.loop import run_mujoco
from twin.outputs.recording import McapRecorder, read_recording, server
from twin.outputs.rerun_view import write_rrd


def _bare(scenario: Any) -> float:
    start = time.perf_counter()
    run_mujoco(scenario)
    return time.perf_counter() - start


def _beside_an_idle_fork(scenario: Any) -> float:
    """The loop while a forked child of this process sleeps: every page the loop writes
    that the two still share is copied first (3.5 us a page here)."""
    start = time.perf_counter()
    child = os.fork()
    if child == 0:  # pragma: no cover - the child only waits to be killed
        time.sleep(60)
        os._exit(0)
    try:
        run_mujoco(scenario)
        return time.perf_counter() - start
    finally:
        os.kill(child, 9)
        os.waitpid(child, 0)


def bench(repeats: int = 15) -> dict[str, Any]:
    """Paired: each recorded run (and each run beside an idle fork) between two bare ones,
    the overhead the median of the pairs' ratios (this machine's speed drifts by 20 % within
    a minute: a median of all bare runs against a median of all recorded ones moved by more
    than the overhead)."""
    scenario = load_scenario("paper")
    bare, recorded, ratios, forked, convert = [], [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        mcap, rrd = Path(tmp) / "paper.mcap", Path(tmp) / "paper.rrd"
        run_mujoco(scenario)  # warm up (imports, caches)
        start = time.perf_counter()
        server.start()  # once a process, off the loop (the CLI starts it while importing)
        McapRecorder.for_scenario(mcap, scenario, "mujoco").close(None)
        server_start = time.perf_counter() - start
        for _ in range(repeats):
            before = _bare(scenario)
            start = time.perf_counter()
            with McapRecorder.for_scenario(mcap, scenario, "mujoco") as recorder:
                run_mujoco(scenario, sinks=[recorder])
                recorder.close(None)
            recorded.append(time.perf_counter() - start)
            idle = _beside_an_idle_fork(scenario)
            after = _bare(scenario)
            bare += [before, after]
            ratios.append(recorded[-1] / ((before + after) / 2.0) - 1.0)
            forked.append(idle / ((before + after) / 2.0) - 1.0)
        for _ in range(3):  # after the pairs: rerun's writer would disturb them
            start = time.perf_counter()
            write_rrd(read_recording(mcap), rrd)
            convert.append(time.perf_counter() - start)
        sizes = mcap.stat().st_size, rrd.stat().st_size
    b, r = statistics.median(bare), statistics.median(recorded)
    return {
        "run_s": b,
        "run_with_mcap_s": r,
        "recording_overhead": statistics.median(ratios),
        "recording_overhead_spread": (min(ratios), max(ratios)),
        "idle_fork_overhead": statistics.median(forked),
        "writer_server_start_s": server_start,
        "mcap_to_rrd_s": statistics.median(convert),
        "mcap_bytes_per_sim_s": sizes[0] / scenario.duration_s,
        "rrd_bytes_per_sim_s": sizes[1] / scenario.duration_s,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    res = bench(args.repeats)
    print(f"recording the paper scenario on the twin (median of {args.repeats})")
    print(
        f"  run without recording {res['run_s']:.3f} s, with MCAP {res['run_with_mcap_s']:.3f} s:"
        f" overhead {res['recording_overhead']:.1%} (median of {args.repeats} pairs, from "
        f"{res['recording_overhead_spread'][0]:.0%} to {res['recording_overhead_spread'][1]:.0%};"
        f" target <= 5 %)"
    )
    print(f"  the loop beside an idle fork of its process (what a writer forked from the twin "
          f"would cost before any work): {res['idle_fork_overhead']:.1%}")  # fmt: skip
    print(f"  the writer server's start (once a process, before the pairs): "
          f"{res['writer_server_start_s']:.3f} s")  # fmt: skip
    print(f"  MCAP -> Rerun conversion {res['mcap_to_rrd_s']:.3f} s")
    print(f"  MCAP {res['mcap_bytes_per_sim_s'] / 1e6:.2f} MB and .rrd "
          f"{res['rrd_bytes_per_sim_s'] / 1e6:.2f} MB per simulated second")  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
