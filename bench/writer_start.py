"""Benchmark: how the recording's writer process starts. The project's writer server
(`twin.outputs.recording.server`: spawned once with posix_spawn, the writer's modules imported once,
each writer forked from it and handed its descriptors over SCM_RIGHTS) against the standard
library's equivalent, multiprocessing's forkserver with the writer module preloaded (each
writer a `Process` whose descriptors travel as `DupFd`s over the same kind of socket).

Measured, each in a fresh interpreter: the first recording's writer start (the server's or
the forkserver's boot included) and the next ones' (median), and the loop's cost of recording
the paper scenario on the twin with each (the median of runs paired with bare ones)."""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from multiprocessing.reduction import DupFd
from pathlib import Path
from typing import Any

_CHILD = r"""
import json, statistics, sys, tempfile, time
from pathlib import Path
sys.path[:0] = [sys.argv[2]]
from bench.writer_start import use_forkserver, measure
if sys.argv[1] == "forkserver":
    use_forkserver()
print(json.dumps(measure(int(sys.argv[3]))))
"""


def _writer_main(fds: list[Any], request: tuple[Any, ...]) -> None:
    """A forkserver child: the descriptors as the writer server would hand them over, the
    versions found once by the preload (`bench._forkserver_preload`)."""
    from bench._forkserver_preload import VERSIONS
    from twin.outputs.recording import writer

    writer.serve_forked([fd.detach() for fd in fds], request, VERSIONS)


def use_forkserver() -> None:
    """Writers started by multiprocessing's forkserver with the writer preloaded, in place of
    the writer server (`twin.outputs.recording.writer.fork_writer`, the one call site)."""
    from twin.outputs.recording import writer

    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(["bench._forkserver_preload"])

    def fork_writer(fds: list[int], request: tuple[Any, ...]) -> Callable[[], int]:
        process = context.Process(target=_writer_main, args=([DupFd(fd) for fd in fds], request))
        process.start()
        return lambda: int(process.pid or 0)

    writer.fork_writer = fork_writer


def measure(repeats: int) -> dict[str, float]:
    from twin.config import load_scenario, parse_scenario, with_overrides
    from twin.engine.loop import run_mujoco
    from twin.outputs.recording import McapRecorder

    paper = load_scenario("paper")
    short = parse_scenario(with_overrides(paper.source_text, {"duration_s": 0.002}))
    starts = []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "run.mcap"
        for _ in range(repeats + 1):
            start = time.perf_counter()
            recorder = McapRecorder.for_scenario(path, short, "mujoco")
            assert recorder.writer_pid  # the server's answer: the writer forked
            starts.append(time.perf_counter() - start)
            recorder.close(None)
        run_mujoco(paper)  # warm
        ratios = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            run_mujoco(paper)
            bare = time.perf_counter() - t0
            t0 = time.perf_counter()
            with McapRecorder.for_scenario(path, paper, "mujoco") as recorder:
                run_mujoco(paper, sinks=[recorder])
                recorder.close(None)
            recorded = time.perf_counter() - t0
            t0 = time.perf_counter()
            run_mujoco(paper)
            after = time.perf_counter() - t0
            ratios.append(recorded / ((bare + after) / 2.0) - 1.0)
    return {"first_start_s": starts[0], "next_start_s": statistics.median(starts[1:]),
            "recording_overhead": statistics.median(ratios)}  # fmt: skip


def bench(repeats: int = 5) -> dict[str, dict[str, float]]:
    root = str(Path(__file__).resolve().parents[1])
    out = {}
    for how in ("writer-server", "forkserver"):
        proc = subprocess.run([sys.executable, "-c", _CHILD, how, root, str(repeats)],
                              capture_output=True, text=True, check=True)  # fmt: skip
        out[how] = json.loads(proc.stdout.strip().splitlines()[-1])
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    res = bench(args.repeats)
    print(f"the recording's writer start, on {os.cpu_count()} cores (each in a fresh interpreter):")
    for how, r in res.items():
        print(f"  {how:13s} first {r['first_start_s'] * 1e3:6.1f} ms, next "
              f"{r['next_start_s'] * 1e3:5.2f} ms, recording overhead on the paper twin "
              f"{r['recording_overhead']:+.1%}")  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
