"""Benchmark: writing a recording's messages. The project's chunk writer
(`twin.outputs.recording.chunks.ChunkWriter`: a chunk per block of 200 samples, zstd level 1,
message
indexes and CRCs) against foxglove-sdk's MCAP writer with the same custom JSON schemas, on the
messages of one paper twin run (read from a recording made first): the time per sample, the
file's size, and that both files hold the same messages. foxglove-sdk is not a dependency:
`pip install foxglove-sdk` to run this; without it the benchmark says so and exits 0."""

from __future__ import annotations

import argparse
import io
import json
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

BLOCK = 200


def _messages(path: Path) -> tuple[list[tuple[str, int, bytes]], dict[str, Any]]:
    from mcap.reader import make_reader

    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        messages = [(c.topic, m.log_time, m.data) for _, c, m in reader.iter_messages()]
    schemas = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
    return messages, schemas


def _ours(messages: list[tuple[str, int, bytes]], schemas: dict[str, Any]) -> bytes:
    from twin.outputs.recording.chunks import ChunkWriter

    buffer = io.BytesIO()
    writer = ChunkWriter(buffer, "bench")
    ids = {}
    for topic, schema in schemas.items():
        ids[topic] = writer.register_channel(
            topic, "json", writer.register_schema(schema.name, schema.encoding, schema.data)
        )
    starts = [i for i, (t, _, _) in enumerate(messages) if t == "/sheet/state"][::BLOCK]
    for a, b in zip(starts, [*starts[1:], len(messages)], strict=True):
        part = messages[a:b]
        writer.add_chunk(np.array([ids[t] for t, _, _ in part], dtype=np.uint16),
                         np.array([lt for _, lt, _ in part], dtype=np.uint64),
                         [d for _, _, d in part])  # fmt: skip
    writer.finish()
    return buffer.getvalue()


def _foxglove(messages: list[tuple[str, int, bytes]], schemas: dict[str, Any], path: Path) -> bytes:
    import foxglove  # type: ignore[import-not-found]  # optional: pip install foxglove-sdk

    context = foxglove.Context()
    with foxglove.open_mcap(path, allow_overwrite=True, context=context):
        channels = {}
        for topic, s in schemas.items():
            schema = foxglove.Schema(name=s.name, encoding=s.encoding, data=s.data)
            channels[topic] = foxglove.Channel(
                topic, message_encoding="json", schema=schema, context=context
            )
        for topic, log_time, data in messages:
            channels[topic].log(data, log_time=log_time)
    return path.read_bytes()


def bench(repeats: int = 7) -> dict[str, Any] | None:
    try:
        import foxglove  # noqa: F401
    except ImportError:
        return None
    from twin.config import load_scenario
    from twin.engine.loop import run_mujoco
    from twin.outputs.recording import McapRecorder

    with tempfile.TemporaryDirectory() as tmp:
        source = Path(tmp) / "paper.mcap"
        scenario = load_scenario("paper")
        with McapRecorder.for_scenario(source, scenario, "mujoco") as recorder:
            run_mujoco(scenario, sinks=[recorder])
            recorder.close(None)
        messages, schemas = _messages(source)
        samples = sum(1 for t, _, _ in messages if t == "/sheet/state")
        out: dict[str, Any] = {"samples": samples, "messages": len(messages)}
        files = {}
        writers = {
            "chunk_writer": lambda: _ours(messages, schemas),
            "foxglove_sdk": lambda: _foxglove(messages, schemas, Path(tmp) / "fx.mcap"),
        }
        for name, write in writers.items():
            times = []
            for _ in range(repeats):
                start = time.perf_counter()
                files[name] = write()
                times.append(time.perf_counter() - start)
            out[name] = {"us_per_sample": statistics.median(times) / samples * 1e6,
                         "bytes": len(files[name])}  # fmt: skip
        for name, data in files.items():
            path = Path(tmp) / f"{name}.mcap"
            path.write_bytes(data)
            out[name]["same_messages"] = _messages(path)[0] == messages
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    res = bench()
    if res is None:
        print("mcap writers: foxglove-sdk is not installed (pip install foxglove-sdk); skipped")
        return
    print(f"writing one paper twin recording ({res['samples']} samples, {res['messages']} "
          "messages, median of 7):")  # fmt: skip
    for name in ("chunk_writer", "foxglove_sdk"):
        r = res[name]
        print(f"  {name:13s} {r['us_per_sample']:5.1f} us a sample, {r['bytes'] / 1e6:.2f} MB, "
              f"same messages: {r['same_messages']}")  # fmt: skip
    ratio = res["foxglove_sdk"]["us_per_sample"] / res["chunk_writer"]["us_per_sample"]
    print(f"  foxglove-sdk / chunk writer: {ratio:.2f}x the time")
    if args.json:
        args.json.write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
