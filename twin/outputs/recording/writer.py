"""`McapRecorder`: one run written to MCAP as it happens, in a writer process, deterministic
and crash-safe."""

from __future__ import annotations

import contextlib
import functools
import importlib
import math
import mmap
import multiprocessing
import os
import pickle
import platform
import signal
import struct
import subprocess
import tempfile
import threading
from collections.abc import Callable
from importlib import metadata
from multiprocessing.connection import Connection
from pathlib import Path
from typing import IO, Any

import msgspec
import numpy as np

from twin import __version__
from twin.config import Scenario
from twin.core.schema import json_text
from twin.engine.blocks import (
    pack,
    unpack,
)
from twin.outputs.outdir import release_inherited
from twin.outputs.recording.chunks import ChunkWriter
from twin.outputs.recording.reader import Recording
from twin.outputs.recording.schema import (
    CONTROLLER_SCHEMA,
    CONTROLLER_TOPIC,
    ESTIMATE_SCHEMA,
    ESTIMATE_TOPIC,
    LIBRARY,
    SCENE_PERIOD_S,
    SENSORS_SCHEMA,
    SENSORS_TOPIC,
    TOPICS,
    TWIN_ONLY,
    RecordingError,
    _signal_schema,
    controller_fields,
    foxglove_schema,
)
from twin.outputs.recording.server import fork_writer
from twin.records.summary import Summary

FloatArray = np.ndarray


def _time(t_ns: int) -> dict[str, int]:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


def versions() -> dict[str, str]:
    """Versions of the run's software (read from package metadata: a recorder imports no
    simulator) and the git commit of the checkout when there is one."""
    out = {"nipstwin": __version__, "python": platform.python_version()}
    for package in ("numpy", "mujoco", "rerun-sdk", "mcap"):
        try:
            out[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            out[package] = "not installed"
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True,
            cwd=Path(__file__).resolve().parent, timeout=5,
        ).stdout.strip()  # fmt: skip
        out["git_commit"] = commit
    except (OSError, subprocess.SubprocessError):
        out["git_commit"] = "unknown"
    return out


def _times_ns(block: dict[str, Any]) -> list[int]:
    """A block's sample times in nanoseconds, the messages' log and publish times."""
    return [round(t * 1e9) for t in np.asarray(block["time_s"], dtype=float).tolist()]


def _layout(fields: dict[str, tuple[int, ...]]) -> list[tuple[str, int]]:
    """(key, width), the keys sorted (as the messages' JSON has them); width 0 is a number, k
    a list of k."""
    return [(key, 0 if fields[key] == () else fields[key][0]) for key in sorted(fields)]


#: The suffix of a recording still being written (or left by a killed process).
PARTIAL_SUFFIX = ".partial"
MEASURED = "measured."  # a block's key of a sensor's reading (`twin.engine.sensing`)
#: The order of a sample's signal messages.
_ORDER = ("/sheet/state", "/reference", "/wheels", CONTROLLER_TOPIC, "/nips", "/sheet/buckle",
          "/analytic")  # fmt: skip
_STATE_NAMES = list(TOPICS["/sheet/state"][1])


def block_fields(block: dict[str, Any], twin: bool) -> dict[str, dict[str, FloatArray]]:
    """Each signal topic's fields of a block, (n,) or (n, k) arrays (`TOPICS`)."""
    p, pdot = np.asarray(block["p"], dtype=float), np.asarray(block["pdot"], dtype=float)
    ref, rate = np.asarray(block["reference"]), np.asarray(block["reference_rate"])
    out = {
        "/sheet/state": dict(zip(_STATE_NAMES, [*p[:, :4].T, *pdot[:, :4].T], strict=True)),
        "/reference": dict(zip(_STATE_NAMES, [*ref.T, *rate.T], strict=True)),
        "/wheels": {"roll_rad": p[:, 4:6], "steer_rad": p[:, 6:8],
                    "roll_rate_rad_s": pdot[:, 4:6], "steer_rate_rad_s": pdot[:, 6:8]},
        CONTROLLER_TOPIC: {"u": block["u"], **block.get("signals", {})},
    }  # fmt: skip
    if "estimate_p" in block:
        est = np.asarray(block["estimate_p"], dtype=float)
        rates = np.asarray(block["estimate_pdot"], dtype=float)
        out[ESTIMATE_TOPIC] = dict(zip(_STATE_NAMES, [*est[:, :4].T, *rates[:, :4].T],
                                       strict=True))  # fmt: skip
        out[SENSORS_TOPIC] = {k.removeprefix(MEASURED): np.asarray(v) for k, v in block.items()
                              if k.startswith(MEASURED)}  # fmt: skip
    if twin:
        analytic = np.asarray(block["analytic_p"], dtype=float)
        out["/nips"] = {key: block[key] for key in TOPICS["/nips"][1]}
        out["/sheet/buckle"] = {"delta_m": p[:, 3], "height_m": block["buckle_height_m"]}
        out["/analytic"] = {
            "x_m": analytic[:, 0], "y_m": analytic[:, 1], "phi_rad": analytic[:, 2],
            "delta_m": analytic[:, 3], "divergence": p[:, :4] - analytic,
            "reconstruction_residual": p[:, :4] - np.asarray(block["reconstruction_p"]),
            "constraint_residual_m_s": block["constraint_residual"]}  # fmt: skip
    return out


def _values(layout: list[tuple[str, int]], fields: dict[str, Any], n: int) -> FloatArray:
    """(n, k): a topic's numbers in its layout's order (booleans as 0 and 1)."""
    return np.column_stack(
        [np.asarray(fields[key], dtype=float).reshape(n, max(width, 1)) for key, width in layout]
    )


#: JSON in C: shortest round-trip floats, NaN and infinities as null (JSON has neither),
#: dict keys sorted (as `_layout` sorts them): 10x faster than json.dumps (measured on this
#: model's messages).
_JSON = msgspec.json.Encoder(order="sorted")


def _texts(layout: list[tuple[str, int]], values: FloatArray) -> list[bytes]:
    """Each row's JSON message (`_messages`), the block's encoded in one call as JSON Lines
    (a message has no newline in it): as fast as filling precompiled templates with numbers
    cut from one encoded list (0.83-0.91 ms against 0.91 ms a block of the creep-robust
    controller's 200 messages), and byte for byte what they wrote."""
    return _JSON.encode_lines(_messages(layout, values)).split(b"\n")[:-1]


def _messages(layout: list[tuple[str, int]], values: FloatArray) -> list[dict[str, Any]]:
    """Each row as the reader decodes its JSON (null read back as None)."""
    rows = values.tolist()
    if not np.isfinite(values).all():
        rows = [[v if math.isfinite(v) else None for v in row] for row in rows]
    spans, at = [], 0
    for key, width in layout:
        spans.append((key, at, width))
        at += max(width, 1)
    return [
        {key: (row[a] if width == 0 else row[a : a + width]) for key, a, width in spans}
        for row in rows
    ]


def _scene_samples(times_ns: list[int], next_ns: int) -> tuple[list[bool], int]:
    """Which samples carry the 3-D scene (at SCENE_PERIOD_S), and the next scene time."""
    period, out = round(SCENE_PERIOD_S * 1e9), []
    for t in times_ns:
        out.append(t >= next_ns)
        if t >= next_ns:
            next_ns = t + period
    return out, next_ns


def _scenes(block: dict[str, Any], times: list[int], b: float,
            r: float) -> dict[int, tuple[tuple[str, dict[str, Any]], ...]]:  # fmt: skip
    """The /tf and /scene messages of a block's scene samples, by sample index: `scene` marks
    them and `section` holds theirs only (`McapRecorder._send_block`)."""
    out: dict[int, tuple[tuple[str, dict[str, Any]], ...]] = {}
    for j, i in enumerate(np.flatnonzero(block["scene"]).tolist()):
        p = np.asarray(block["p"][i], dtype=float)
        out[i] = (("/tf", frames(times[i], p, b, r)),
                  ("/scene", scene(times[i], block["section"][j], b, r)))  # fmt: skip
    return out


class _Layouts:
    """The topics' layouts, the controller's and the sensing's laid out by the first block."""

    def __init__(self, plant: str) -> None:
        self.twin = plant == "mujoco"
        self.topics = [t for t in _ORDER if (self.twin or t not in TWIN_ONLY)]
        self.layouts = {topic: _layout(fields) for topic, (_, fields) in TOPICS.items()}

    def first(self, block: dict[str, Any]) -> list[tuple[str, str, dict[str, tuple[int, ...]]]]:
        """The topics laid out by the run's first block (topic, schema name, fields): the
        controller's, and with sensing the estimate's and the sensors' (none after)."""
        if CONTROLLER_TOPIC in self.layouts:
            return []
        fields = controller_fields({k: v[0] for k, v in block.get("signals", {}).items()})
        self.layouts[CONTROLLER_TOPIC] = _layout(fields)
        out = [(CONTROLLER_TOPIC, CONTROLLER_SCHEMA, fields)]
        if "estimate_p" in block:
            readings: dict[str, tuple[int, ...]] = {
                k.removeprefix(MEASURED): () for k in block if k.startswith(MEASURED)
            }
            out += [(ESTIMATE_TOPIC, ESTIMATE_SCHEMA, TOPICS["/sheet/state"][1]),
                    (SENSORS_TOPIC, SENSORS_SCHEMA, readings)]  # fmt: skip
            for topic, _, topic_fields in out[1:]:
                self.layouts[topic] = _layout(topic_fields)
                self.topics.append(topic)
        return out


class _Encoder:
    """A run's messages, encoded and written to an MCAP stream block by block (in the writer
    process, `_serve`)."""

    def __init__(self, file: IO[bytes], metadata: dict[str, dict[str, str]], plant: str,
                 b: float, r: float, versions: dict[str, str]) -> None:  # fmt: skip
        self._file = file
        self._writer = ChunkWriter(self._file, library=LIBRARY)
        #: The run's software (`versions`, found once by the writer server).
        self.versions = versions
        for name, data in {**metadata, "versions": self.versions}.items():
            self._writer.add_metadata(name, data)
        self.b, self.r = b, r
        self._layouts = _Layouts(plant)
        self._channels: dict[str, int] = {}
        for topic in TOPICS:
            if topic in self._layouts.topics:
                name, fields = TOPICS[topic]
                self._register(topic, name, _signal_schema(name, fields))
        for topic, name in (
            ("/tf", "foxglove.FrameTransforms"),
            ("/scene", "foxglove.SceneUpdate"),
        ):
            self._register(topic, name, foxglove_schema(name))
        self._file.flush()

    def _register(self, topic: str, name: str, schema: bytes) -> None:
        schema_id = self._writer.register_schema(name, "jsonschema", schema)
        self._channels[topic] = self._writer.register_channel(topic, "json", schema_id)

    def write_block(self, block: dict[str, Any]) -> None:
        """A block's samples as one chunk (each sample's messages in `_ORDER`, then its
        scene), flushed: what a block holds is on disk once this returns."""
        layouts = self._layouts
        for topic, name, fields in layouts.first(block):
            self._register(topic, name, _signal_schema(name, fields))
        n = len(block["time_s"])
        times = _times_ns(block)
        per_topic = block_fields(block, layouts.twin)
        texts = [
            (self._channels[topic], _texts(layouts.layouts[topic],
                                           _values(layouts.layouts[topic], per_topic[topic], n)))
            for topic in layouts.topics
        ]  # fmt: skip
        scenes = _scenes(block, times, self.b, self.r)
        sample_channels = [channel for channel, _ in texts]
        channels: list[int] = []
        at: list[int] = []
        data: list[bytes] = []
        for i, t_ns in enumerate(times):
            data += [topic_texts[i] for _, topic_texts in texts]
            channels += sample_channels
            for topic, message in scenes.get(i, ()):
                data.append(_JSON.encode(message))
                channels.append(self._channels[topic])
            at += [t_ns] * (len(data) - len(at))
        self._writer.add_chunk(np.array(channels, dtype=np.uint16),
                               np.array(at, dtype=np.uint64), data)  # fmt: skip
        self._writer.flush()

    def finish(self, metadata: dict[str, dict[str, str]]) -> None:
        """The closing metadata (the failure, the summary), the summary section, the footer."""
        for name, data in metadata.items():
            self._writer.add_metadata(name, data)
        self._writer.finish()
        self._file.close()


class Mirror:
    """The recording of a run's blocks as `read_recording` reads the file `_Encoder` writes
    of them back (tested equal), built block by block as they are written (`add`): the
    replay needs no second pass over the file."""

    def __init__(self, path: Path, plant: str, b: float, r: float) -> None:
        self.rec = Recording(path=path, complete=False)
        self.layouts, self.b, self.r = _Layouts(plant), b, r

    def add(self, block: dict[str, Any]) -> None:
        rec, layouts = self.rec, self.layouts
        layouts.first(block)
        n = len(block["time_s"])
        times = _times_ns(block)
        per_topic = block_fields(block, layouts.twin)
        for topic in layouts.topics:
            values = _values(layouts.layouts[topic], per_topic[topic], n)
            rec.messages.setdefault(topic, []).extend(_messages(layouts.layouts[topic], values))
            rec.times_ns.setdefault(topic, []).extend(times)
        for i, messages in _scenes(block, times, self.b, self.r).items():
            for topic, message in messages:
                rec.messages.setdefault(topic, []).append(message)
                rec.times_ns.setdefault(topic, []).append(times[i])

    def recording(self, metadata: dict[str, dict[str, str]]) -> Recording:
        """The recording, closed with `metadata` (all of it: the run's, the versions, the
        closing)."""
        self.rec.metadata = {k: dict(v) for k, v in metadata.items()}
        self.rec.complete = True
        return self.rec


def _half_turn(angle: float) -> tuple[float, float]:
    """sin and cos of half `angle`, NaN for an angle that is not finite (a diverged run's
    last sample: written as null, not a writer that fails on a math domain error)."""
    if not math.isfinite(angle):
        return math.nan, math.nan
    return math.sin(angle / 2.0), math.cos(angle / 2.0)


def _yaw_quat(angle: float) -> dict[str, float]:
    z, w = _half_turn(angle)
    return {"x": 0.0, "y": 0.0, "z": z, "w": w}


def _x_quat(angle: float) -> dict[str, float]:
    x, w = _half_turn(angle)
    return {"x": x, "y": 0.0, "z": 0.0, "w": w}


def frames(t_ns: int, p: FloatArray, b: float, r: float) -> dict[str, Any]:
    """The /tf message: the sheet's frame, each fork's steering and each wheel's rolling."""
    stamp = _time(t_ns)
    transforms = [{
        "timestamp": stamp, "parent_frame_id": "world", "child_frame_id": "sheet",
        "translation": {"x": float(p[0]), "y": float(p[1]), "z": 0.0},
        "rotation": _yaw_quat(float(p[2]))}]  # fmt: skip
    for k, side in enumerate(("left", "right")):
        # the steering is clockwise
        transforms.append({
            "timestamp": stamp, "parent_frame_id": "world", "child_frame_id": f"{side}_fork",
            "translation": {"x": (-b, b)[k], "y": 0.0, "z": r},
            "rotation": _yaw_quat(-float(p[6 + k]))})  # fmt: skip
        transforms.append({
            "timestamp": stamp, "parent_frame_id": f"{side}_fork",
            "child_frame_id": f"{side}_wheel", "translation": {"x": 0.0, "y": 0.0, "z": 0.0},
            "rotation": _x_quat(float(p[4 + k]))})  # fmt: skip
    return {"transforms": transforms}


def scene(t_ns: int, section: FloatArray, b: float, r: float) -> dict[str, Any]:
    """The /scene message: the sheet's section at the nip line, the two wheels."""
    stamp, zero = _time(t_ns), {"sec": 0, "nsec": 0}
    sheet = {
        "timestamp": stamp, "frame_id": "world", "id": "sheet", "lifetime": zero,
        "frame_locked": False, "metadata": [],
        "lines": [{"type": 0, "pose": {"position": {"x": 0, "y": 0, "z": 0},
                                       "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
                   "thickness": 2.0, "scale_invariant": True,
                   "points": [{"x": x, "y": y, "z": z}
                              for x, y, z in np.asarray(section).tolist()],
                   "color": {"r": 0.95, "g": 0.95, "b": 0.85, "a": 1.0}, "colors": [],
                   "indices": []}],
        "spheres": [], "arrows": [], "cubes": [], "cylinders": [], "triangles": [],
        "texts": [], "models": []}  # fmt: skip
    wheels = []
    for side in ("left", "right"):
        wheels.append({
            "timestamp": stamp, "frame_id": f"{side}_wheel", "id": f"{side}_wheel",
            "lifetime": zero, "frame_locked": True, "metadata": [],
            "spheres": [{"pose": {"position": {"x": 0, "y": 0, "z": 0},
                                  "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
                         "size": {"x": 2 * r, "y": 2 * r, "z": 2 * r},
                         "color": {"r": 0.15, "g": 0.15, "b": 0.15, "a": 0.8}}],
            "lines": [], "arrows": [], "cubes": [], "cylinders": [], "triangles": [],
            "texts": [], "models": []})  # fmt: skip
    return {"deletions": [], "entities": [sheet, *wheels]}


#: The failure a writer process records when its twin process ended without closing.
ORPHANED = "the twin process ended before it closed the recording (killed?)"


class Replay:
    """A run's Rerun replay (`twin.outputs.rerun_view.write_rrd`), made in its writer process
    from the blocks the writer was sent, once the MCAP is finished: the twin process never
    imports Rerun (0.5-0.6 s) nor builds the replay (0.16-0.22 s at the close, measured).
    Rerun is imported on a thread from the writer's start and the recording is built block by
    block (`Mirror`) while the run goes on (the writer is otherwise idle between blocks), so
    only Rerun's logging (0.06 s) is left when the run closes."""

    def __init__(self, path: Path, mcap: Path, metadata: dict[str, dict[str, str]], plant: str,
                 b: float, r: float, versions: dict[str, str]) -> None:  # fmt: skip
        self.path, self.metadata = path, {**metadata, "versions": versions}
        #: The recording so far, a block at a time as the writer writes them.
        self.mirror = Mirror(mcap, plant, b, r)
        self._import = threading.Thread(target=importlib.import_module,
                                        args=("twin.outputs.rerun_view",), daemon=True)  # fmt: skip
        self._import.start()

    def write(self, closing: dict[str, dict[str, str]]) -> Exception | None:
        """The .rrd of the recording as it was closed with `closing` (the summary, the
        failure); the error that kept it from being written, for the twin process to raise
        (an `OSError` naming the .rrd, a `RecordingError`), or None."""
        recording = self.mirror.recording({**self.metadata, **closing})
        self._import.join()
        from twin.outputs.rerun_view import write_rrd

        try:
            write_rrd(recording, self.path)
        except OSError as exc:
            return OSError(exc.errno, exc.strerror, exc.filename or str(self.path))
        except Exception as exc:
            return RecordingError(f"the run's replay {str(self.path)!r} failed: {exc!r}")
        return None


class _Pipe:
    """The pipe between the twin process and its writer: a block goes as its arrays' bytes
    (`pack`, tag ``B``), any other message pickled (tag ``P``)."""

    def __init__(self, conn: Connection) -> None:
        self.conn = conn

    def send(self, message: tuple[Any, ...]) -> None:
        if message[0] == "block":
            self.conn.send_bytes(b"B" + pack(message[1]))
        else:
            self.conn.send_bytes(b"P" + pickle.dumps(message, protocol=5))

    def recv(self) -> tuple[Any, ...]:
        data = memoryview(self.conn.recv_bytes())
        if data[:1] == b"B":
            return ("block", unpack(data[1:]))
        return pickle.loads(data[1:])

    def close(self) -> None:
        self.conn.close()


def serve_forked(fds: list[int], request: tuple[Any, ...], versions: dict[str, str]) -> None:
    """The writer process, forked by the writer server (`twin.outputs.recording.server`): `fds` the
    pipe, the file and the counter of blocks written (`McapRecorder`), `request` the
    encoder's arguments."""
    pipe, file, counter = fds
    metadata, plant, b, r, path, replay = request
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the twin process stops the run and closes
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    release_inherited((pipe, file, counter))  # the server's socket
    written = mmap.mmap(counter, 8)  # (its own copy of the descriptor)
    os.close(counter)
    keep = None if replay is None else Replay(Path(replay), Path(path), metadata, plant, b, r,
                                              versions)  # fmt: skip
    start = functools.partial(_Encoder, os.fdopen(file, "wb"), metadata, plant, b, r, versions)
    _serve(start, _Pipe(Connection(pipe)), written, Path(path), keep)


def _serve(start: Callable[[], _Encoder], conn: _Pipe, written: mmap.mmap, path: Path,
           replay: Replay | None = None) -> None:  # fmt: skip
    """The writer process: the file's header and metadata, then blocks in, each written and
    flushed and counted in `written`; "sync" answered once everything before it is written,
    "close" once the file is finished, and then, with a `replay`, "replayed" once the
    run's .rrd is written (`Replay`). If the twin process goes away (its end of the pipe
    closes), what it sent is finished as a valid, closed MCAP without a summary
    (`ORPHANED`)."""
    try:
        encoder = start()
        while True:
            try:
                message = conn.recv()
            except (EOFError, OSError):
                break
            reply = _answer(encoder, message, written)
            if replay is not None and message[0] == "block":
                replay.mirror.add(message[1])
            if reply is None:
                continue
            try:
                conn.send(reply)
            except OSError:
                break
            if reply[0] == "done":
                if replay is not None:
                    with contextlib.suppress(OSError):  # the twin process may be gone
                        conn.send(("replayed", replay.write(message[1])))
                return
        encoder.finish({"failure": {"error": ORPHANED}})
    except OSError as exc:  # a full disk, say: named with the file, for `twin.core.errors.writing`
        _report(conn, written, OSError(exc.errno, exc.strerror, str(path)))
    except Exception as exc:
        _report(conn, written, RecordingError(f"the recording's writer failed: {exc!r}"))


#: The writer's count of blocks written (`written`, shared with the twin process) once it
#: failed: the twin process then reads why from the pipe.
_FAILED = -1


def _count(written: mmap.mmap, value: int | None = None) -> int:
    """The blocks written so far, in memory both processes map (set when `value` is given):
    the twin process reads it instead of waiting for an acknowledgement through the pipe
    (each read or write of the pipe is a system call, 15-35 us on this machine)."""
    if value is not None:
        struct.pack_into("<q", written, 0, value)
    return int(struct.unpack_from("<q", written)[0])


def _answer(encoder: _Encoder, message: tuple[Any, ...],
            written: mmap.mmap) -> tuple[Any, ...] | None:  # fmt: skip
    """A block written (and counted; no answer), "sync" answered ("ack") or the file
    finished ("done", with the versions it recorded): the writer's one job, in the writer
    process (`_serve`) or in this one (`_InProcess`)."""
    if message[0] == "block":
        encoder.write_block(message[1])
        _count(written, _count(written) + 1)
        return None
    if message[0] == "sync":
        return ("ack",)
    encoder.finish(message[1])
    return ("done", encoder.versions)


def _report(conn: _Pipe, written: mmap.mmap, exc: Exception) -> None:
    _count(written, _FAILED)
    with contextlib.suppress(OSError):  # the twin process may be gone too
        conn.send(("failed", exc))


class _InProcess:
    """The writer's side in this process, for a process that may not start one (a daemonic
    pool worker: a sweep's or a study's run): the same messages, answered at once."""

    def __init__(self, start: Callable[[], _Encoder], written: mmap.mmap, path: Path) -> None:
        self.encoder, self.written, self.path = start(), written, path
        self._replies: list[tuple[Any, ...]] = []

    def send(self, message: tuple[Any, ...]) -> None:
        try:
            reply = _answer(self.encoder, message, self.written)
        except OSError as exc:
            _count(self.written, _FAILED)
            reply = ("failed", OSError(exc.errno, exc.strerror, str(self.path)))
        if reply is not None:
            self._replies.append(reply)

    def recv(self) -> tuple[Any, ...]:
        return self._replies.pop(0)

    def close(self) -> None:
        pass


class McapRecorder:
    """Writes one run as it happens: `write_block(block)` (a `twin.engine.loop.BlockSink`: every
    loop hands it `twin.engine.blocks`' blocks), `close(summary)` at the end.

    The encoding and writing happen in a writer process, forked from this process's writer
    server (`twin.outputs.recording.server`) once the file is open (so a bad path fails here, at
    once; the writer writes its header): the loop only hands it blocks of `BLOCK_SAMPLES` samples
    (smaller at the run's end, `block_samples`). Not forked from the twin process itself, which
    would then copy every page of its memory that it writes while the writer lives (1.2-3.7 % of
    the loop, measured), nor spawned (an interpreter takes 0.3 s to import its way to the first
    block): the server has imported the writer's modules (mcap, zstandard, msgspec, numpy;
    neither numba nor MuJoCo) once. At most one block is in flight: before a block is sent, the
    one before it is on disk (written and flushed: the writer's count of blocks written, in
    shared memory, says so, or the twin waits for it). So a SIGKILL of the twin and its writer
    together loses at most the block being filled and the block being written; a kill of the
    twin process alone loses only the block being filled, and the writer closes the file with
    what it was sent (a valid MCAP that reads as incomplete).
    """

    def __init__(self, path: Path, *, scenario_text: str, plant: str, sheet: str,
                 nip_half_span_m: float, wheel_radius_m: float,
                 replay: Path | None = None) -> None:  # fmt: skip
        self.path = path
        #: Where the run's Rerun replay goes once the file is closed (`Replay`, made by the
        #: writer; `wait_replay`), or None.
        self.replay = replay
        self._replay_waited = replay is None
        #: Written here, renamed to `path` when closed: a complete recording is never replaced
        #: by a partial one, and a killed process leaves `NAME.mcap.partial` (readable).
        self.partial_path = path.with_name(path.name + PARTIAL_SUFFIX)
        self._plant, self._b, self._r = plant, nip_half_span_m, wheel_radius_m
        self._metadata: dict[str, dict[str, str]] = {
            "scenario": {"toml": scenario_text},
            "run": {"plant": plant, "sheet": sheet, "nip_half_span_m": repr(nip_half_span_m),
                    "wheel_radius_m": repr(wheel_radius_m)},
        }  # fmt: skip
        path.parent.mkdir(parents=True, exist_ok=True)
        file = self.partial_path.open("wb")
        self._writer_pid: Callable[[], int] | None = None  # `writer_pid`, once answered
        self._conn: Any
        if multiprocessing.current_process().daemon:
            # a pool worker: the pool's processes already use every core; written here
            self._written = mmap.mmap(-1, 8)
            start = functools.partial(_Encoder, file, self._metadata, plant, nip_half_span_m,
                                      wheel_radius_m, versions())  # fmt: skip
            self._conn = _InProcess(start, self._written, path)
        else:
            with file, tempfile.TemporaryFile() as counter:  # the writer has its copies
                os.ftruncate(counter.fileno(), 8)
                self._written = mmap.mmap(counter.fileno(), 8)  # shared with it (`_count`)
                ours, theirs = multiprocessing.Pipe()
                with theirs:
                    self._writer_pid = fork_writer(
                        [theirs.fileno(), file.fileno(), counter.fileno()],
                        (self._metadata, plant, nip_half_span_m, wheel_radius_m, str(path),
                         None if replay is None else str(replay)),
                    )  # fmt: skip
                self._conn = _Pipe(ours)
        self._layouts = _Layouts(plant)  # the controller's layout checked here, at once
        self._sent = 0  # the samples sent
        self._blocks: list[dict[str, Any]] = []  # what was sent: the replay's source
        self._versions: dict[str, str] = {}  # what the writer recorded, once closed
        self._next_scene_ns = 0
        self._mirror: Recording | None = None
        self._closing: dict[str, dict[str, str]] | None = None  # the metadata close wrote
        self.closed = False

    @property
    def writer_pid(self) -> int | None:
        """The writer's process id (None when it writes in this process)."""
        return None if self._writer_pid is None else self._writer_pid()

    def _pid_text(self) -> str:
        """The writer's pid for a message about it ("unknown" if its server never answered)."""
        try:
            return str(self.writer_pid)
        except RecordingError:
            return "unknown"

    @classmethod
    def for_scenario(cls, path: Path, scenario: Scenario, plant: str,
                     replay: Path | None = None) -> McapRecorder:  # fmt: skip
        """The recorder of a run of `scenario` on `plant` ("analytic" or "mujoco"), with its
        Rerun replay at `replay` once closed (None: none)."""
        return cls(
            path,
            replay=replay,
            scenario_text=scenario.source_text,
            plant=plant,
            sheet=scenario.sheet.kind.value if plant == "mujoco" else "none",
            nip_half_span_m=scenario.mechanism.nip_half_span_m,
            wheel_radius_m=scenario.mechanism.wheel_radius_m,
        )

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: object
    ) -> None:
        if not self.closed:
            self.close(None, error=f"{kind.__name__}: {exc}" if kind else None)

    def write_block(self, block: dict[str, Any]) -> None:
        """Samples as a block (`twin.engine.blocks`): the keys of a loop row (`time_s`,
        `p`, `pdot`, `u`, ...; twin rows also `normal_force_n`, ..., `section`), each with a
        leading sample axis."""
        self._send_block(block)

    def _send_block(self, block: dict[str, Any]) -> None:
        """The block sent with its scene samples marked (`scene`, at SCENE_PERIOD_S) and the
        sheet's section of those only (a fifth of the samples, half the block's bytes)."""
        if self.closed:
            raise RecordingError(f"{str(self.path)!r} is closed: no more samples can be written")
        self._layouts.first(block)  # a bad signal name fails in the loop, not the writer
        times = _times_ns(block)
        marks, self._next_scene_ns = _scene_samples(times, self._next_scene_ns)
        scene = np.array(marks, dtype=bool)
        block = {**block, "scene": scene, "section": np.asarray(block["section"])[scene]}
        written = _count(self._written)
        if written == _FAILED or written < len(self._blocks):  # the block before isn't on disk
            self._ask(("sync",), "ack")
        try:
            self._conn.send(("block", block))
        except OSError as exc:  # the pipe: the writer process is gone
            raise self._gone() from exc
        self._blocks.append(block)
        self._sent += len(block["time_s"])

    def _ask(self, message: tuple[Any, ...], expected: str) -> Any:
        """`message` sent and the writer's answer to it (a writer that failed or went away
        raises why: its last word is still in the pipe)."""
        with contextlib.suppress(OSError):
            self._conn.send(message)
        try:
            reply = self._conn.recv()
        except (EOFError, OSError) as exc:
            raise self._gone() from exc
        if reply[0] == "failed":
            self._abandon()
            raise reply[1]
        assert reply[0] == expected, reply[0]
        return reply[1] if len(reply) > 1 else None

    def _gone(self) -> RecordingError:
        self._abandon()
        return RecordingError(f"the recording's writer process (pid {self._pid_text()}) ended "
                              f"before {str(self.partial_path)!r} was closed")  # fmt: skip

    def _abandon(self) -> None:
        self.closed = True
        self._conn.close()
        self._written.close()

    def recording(self) -> Recording:
        """The recording as `read_recording` would read the file back (tested equal), for
        the replay, built from the blocks written (`Mirror`): no second pass over the file.
        Known once the file is closed."""
        if not self.closed or self._closing is None:
            raise RecordingError(f"{str(self.path)!r} is not closed")
        if self._mirror is None:
            meta = {**self._metadata, "versions": self._versions, **self._closing}
            built = Mirror(self.path, self._plant, self._b, self._r)
            for block in self._blocks:
                built.add(block)
            self._mirror = built.recording(meta)
        return self._mirror

    def close(self, summary: Summary | None, error: str | None = None) -> None:
        """Finish the file: the run's summary as metadata (null when there is none; wall-clock
        figures left out so that the file stays reproducible), `error` (why a run that wrote
        no summary stopped) as metadata "failure", then the summary section and footer; the
        file is renamed to its final name."""
        if self.closed:
            return
        clean = (
            None
            if summary is None
            else msgspec.structs.replace(summary, wall_time_s=None, real_time_factor=None)
        )
        closing = {} if error is None else {"failure": {"error": error}}
        closing["summary"] = {"json": json_text(clean, indent=None)}
        self._versions = self._ask(("close", closing), "done")
        # The file is finished: the writer exits on its own (once it has written the replay),
        # reaped later (multiprocessing does at the next start and at exit), its exit
        # (3-5 ms) off the run's path.
        self.closed = True
        if self._replay_waited or not isinstance(self._conn, _Pipe):
            self._conn.close()
        self._written.close()
        os.replace(self.partial_path, self.path)
        self._closing = closing

    def wait_replay(self) -> None:
        """The run's replay written at `replay` (after `close`): by the writer process, which
        built it while this process went on (`Replay`), or here when the writer is this
        process. Raises what kept it from being written (an `OSError` naming the file, a
        `RecordingError`)."""
        if self._replay_waited:
            return
        assert self.replay is not None
        self._replay_waited = True
        if not isinstance(self._conn, _Pipe):
            from twin.outputs.rerun_view import write_rrd

            write_rrd(self.recording(), self.replay)
            return
        try:
            reply = self._conn.recv()
        except (EOFError, OSError) as exc:
            raise RecordingError(
                f"the recording's writer process (pid {self._pid_text()}) "
                f"ended before it wrote {str(self.replay)!r}"
            ) from exc
        finally:
            self._conn.close()
        assert reply[0] == "replayed", reply[0]
        if reply[1] is not None:
            raise reply[1]
