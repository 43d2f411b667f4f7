"""Benchmark: the cost of recording. The paper scenario on the twin, without and with the
MCAP recorder streaming every sample (same process, alternating runs, median of each), the
MCAP-to-Rerun conversion, and the files' sizes per simulated second.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from twin.config import load_scenario
from twin.loop import run_mujoco
from twin.recording import McapRecorder, read_recording
from twin.rerun_view import write_rrd


def bench(repeats: int = 3) -> dict[str, Any]:
    scenario = load_scenario("paper")
    bare, recorded, convert = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        mcap, rrd = Path(tmp) / "paper.mcap", Path(tmp) / "paper.rrd"
        run_mujoco(scenario)  # warm up (imports, caches)
        for _ in range(repeats):
            start = time.perf_counter()
            run_mujoco(scenario)
            bare.append(time.perf_counter() - start)
            start = time.perf_counter()
            with McapRecorder.for_scenario(mcap, scenario, "mujoco") as recorder:
                run_mujoco(scenario, sinks=[recorder])
                recorder.close(None)
            recorded.append(time.perf_counter() - start)
            start = time.perf_counter()
            write_rrd(read_recording(mcap), rrd)
            convert.append(time.perf_counter() - start)
        sizes = mcap.stat().st_size, rrd.stat().st_size
    b, r = statistics.median(bare), statistics.median(recorded)
    return {
        "run_s": b,
        "run_with_mcap_s": r,
        "recording_overhead": r / b - 1.0,
        "mcap_to_rrd_s": statistics.median(convert),
        "mcap_bytes_per_sim_s": sizes[0] / scenario.duration_s,
        "rrd_bytes_per_sim_s": sizes[1] / scenario.duration_s,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    res = bench(args.repeats)
    print(f"recording the paper scenario on the twin (median of {args.repeats})")
    print(
        f"  run without recording {res['run_s']:.3f} s, with MCAP {res['run_with_mcap_s']:.3f} s:"
        f" overhead {res['recording_overhead']:.0%} (target <= 5 %)"
    )
    print(f"  MCAP -> Rerun conversion {res['mcap_to_rrd_s']:.3f} s")
    print(f"  MCAP {res['mcap_bytes_per_sim_s'] / 1e6:.2f} MB and .rrd "
          f"{res['rrd_bytes_per_sim_s'] / 1e6:.2f} MB per simulated second")  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
