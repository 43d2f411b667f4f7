"""`McapRecorder`: one run written to MCAP as it happens, deterministic and crash-safe."""

from __future__ import annotations

import json
import math
import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path
from typing import IO, Any

import msgspec
import numpy as np
from mcap.writer import CompressionType, Writer

from twin import __version__
from twin.config import Scenario
from twin.recording.reader import Recording
from twin.recording.schema import (
    _TEMPLATES,
    CHUNK_BYTES,
    CONTROLLER_SCHEMA,
    CONTROLLER_TOPIC,
    FOXGLOVE_SCHEMAS,
    LIBRARY,
    SCENE_PERIOD_S,
    TOPICS,
    TWIN_ONLY,
    _schema,
    _signal_schema,
    _template,
    controller_fields,
)
from twin.schema import json_text
from twin.summary import Summary

FloatArray = np.ndarray


def _time(t_ns: int) -> dict[str, int]:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


def _yaw_quat(angle: float) -> dict[str, float]:
    return {"x": 0.0, "y": 0.0, "z": math.sin(angle / 2.0), "w": math.cos(angle / 2.0)}


def _x_quat(angle: float) -> dict[str, float]:
    return {"x": math.sin(angle / 2.0), "y": 0.0, "z": 0.0, "w": math.cos(angle / 2.0)}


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


def _layout(fields: dict[str, tuple[int, ...]]) -> list[tuple[str, int]]:
    """(key, width) in the template's order; width 0 is a number, k a list of k."""
    return [(key, 0 if fields[key] == () else fields[key][0]) for key in sorted(fields)]


#: The suffix of a recording still being written (or left by a killed process).
PARTIAL_SUFFIX = ".partial"


class McapRecorder:
    """Writes one run as it happens: `write(row)` per sample, `close(summary)` at the end."""

    def __init__(self, path: Path, *, scenario_text: str, plant: str, sheet: str,
                 nip_half_span_m: float, wheel_radius_m: float) -> None:  # fmt: skip
        self.path = path
        #: Written here, renamed to `path` when closed: a complete recording is never replaced
        #: by a partial one, and a killed process leaves `NAME.mcap.partial` (readable).
        self.partial_path = path.with_name(path.name + PARTIAL_SUFFIX)
        path.parent.mkdir(parents=True, exist_ok=True)
        self._file: IO[bytes] = self.partial_path.open("wb")
        self._writer = Writer(
            self._file, chunk_size=CHUNK_BYTES, compression=CompressionType.ZSTD, enable_crcs=True
        )
        self._writer.start(profile="", library=LIBRARY)
        #: What the file holds, kept as the reader would decode it (`recording()`): the
        #: replay is built from it instead of reading the file back.
        self._mirror = Recording(path=path, complete=False)
        self._metadata("scenario", {"toml": scenario_text})
        self._metadata("versions", versions())
        self._metadata("run", {
            "plant": plant, "sheet": sheet, "nip_half_span_m": repr(nip_half_span_m),
            "wheel_radius_m": repr(wheel_radius_m)})  # fmt: skip
        self.b, self.r = nip_half_span_m, wheel_radius_m
        self._channels: dict[str, int] = {}
        topics = [t for t in TOPICS if plant == "mujoco" or t not in TWIN_ONLY]
        for topic in topics:
            name, fields = TOPICS[topic]
            schema = self._writer.register_schema(name, "jsonschema", _signal_schema(name, fields))
            self._channels[topic] = self._writer.register_channel(topic, "json", schema)
        for topic, name in (
            ("/tf", "foxglove.FrameTransforms"),
            ("/scene", "foxglove.SceneUpdate"),
        ):
            schema = self._writer.register_schema(
                name, "jsonschema", _schema(name, FOXGLOVE_SCHEMAS[name])
            )
            self._channels[topic] = self._writer.register_channel(topic, "json", schema)
        self._sequence = 0
        self._next_scene_ns = 0
        self._templates = dict(_TEMPLATES)
        self._layouts = {topic: _layout(fields) for topic, (_, fields) in TOPICS.items()}
        self.closed = False

    @classmethod
    def for_scenario(cls, path: Path, scenario: Scenario, plant: str) -> McapRecorder:
        """The recorder of a run of `scenario` on `plant` ("analytic" or "mujoco")."""
        return cls(
            path,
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

    def _metadata(self, name: str, data: dict[str, str]) -> None:
        self._writer.add_metadata(name, data)
        self._mirror.metadata[name] = dict(data)

    def _add(self, topic: str, t_ns: int, data: bytes, message: dict[str, Any]) -> None:
        self._writer.add_message(self._channels[topic], t_ns, data, t_ns, self._sequence)
        self._sequence += 1
        self._mirror.times_ns.setdefault(topic, []).append(t_ns)
        self._mirror.messages.setdefault(topic, []).append(message)

    def recording(self) -> Recording:
        """The recording as `read_recording` would read the file back (tested equal), for
        the replay: no second pass over the file."""
        return self._mirror

    def _put(self, topic: str, t_ns: int, message: dict[str, Any]) -> None:
        data = json.dumps(message, sort_keys=True, separators=(",", ":")).encode()
        self._add(topic, t_ns, data, message)

    def _put_fields(self, topic: str, t_ns: int, values: dict[str, Any]) -> None:
        """A signal message through its precompiled template (json.dumps of a dict costs
        ~40 us; this ~5 us), keys sorted like json.dumps(sort_keys=True) would."""
        template, _ = self._templates[topic]
        flat: list[float] = []
        for key, width in self._layouts[topic]:
            value = values[key]
            if width == 0:  # a number, numpy scalar or 0-d array
                flat.append(float(value))
            elif isinstance(value, np.ndarray) and value.dtype == np.float64:
                flat.extend(value.tolist())
            else:  # a list, or booleans (sliding, lost contact): as numbers
                flat.extend(np.asarray(value, dtype=float).tolist())
        text = template % tuple(flat)
        if "nan" in text or "inf" in text:  # JSON has no NaN or Infinity: they are null
            slots = tuple(repr(v) if math.isfinite(v) else "null" for v in flat)
            text = template.replace("%r", "%s") % slots
            values_read: list[float | None] = [v if math.isfinite(v) else None for v in flat]
        else:
            values_read = list(flat)
        message: dict[str, Any] = {}
        at = 0
        for key, width in self._layouts[topic]:  # as the reader decodes the JSON
            if width == 0:
                message[key] = values_read[at]
                at += 1
            else:
                message[key] = values_read[at : at + width]
                at += width
        self._add(topic, t_ns, text.encode(), message)

    def write(self, row: dict[str, Any]) -> None:
        """One sample: the keys of a loop row (`time_s`, `p`, `pdot`, `u`, ...; twin rows also
        `normal_force_n`, ..., `section`)."""
        t_ns = round(float(row["time_s"]) * 1e9)
        p, pdot = np.asarray(row["p"], dtype=float), np.asarray(row["pdot"], dtype=float)
        ref, ref_rate = row["reference"], row["reference_rate"]
        names = list(TOPICS["/sheet/state"][1])
        self._put_fields("/sheet/state", t_ns, dict(zip(names, [*p[:4], *pdot[:4]], strict=True)))
        self._put_fields("/reference", t_ns, dict(zip(names, [*ref, *ref_rate], strict=True)))
        self._put_fields("/wheels", t_ns, {
            "roll_rad": p[4:6], "steer_rad": p[6:8], "roll_rate_rad_s": pdot[4:6],
            "steer_rate_rad_s": pdot[6:8]})  # fmt: skip
        signals = row.get("signals", {})
        if CONTROLLER_TOPIC not in self._channels:  # laid out by the first command
            fields = controller_fields(signals)
            schema = self._writer.register_schema(
                CONTROLLER_SCHEMA, "jsonschema", _signal_schema(CONTROLLER_SCHEMA, fields)
            )
            self._channels[CONTROLLER_TOPIC] = self._writer.register_channel(
                CONTROLLER_TOPIC, "json", schema
            )
            self._templates[CONTROLLER_TOPIC] = _template(fields)
            self._layouts[CONTROLLER_TOPIC] = _layout(fields)
        self._put_fields(CONTROLLER_TOPIC, t_ns, {"u": row["u"], **signals})
        if "/nips" in self._channels:
            self._put_fields("/nips", t_ns, row)
            self._put_fields(
                "/sheet/buckle", t_ns, {"delta_m": p[3], "height_m": row["buckle_height_m"]}
            )
            analytic = np.asarray(row["analytic_p"], dtype=float)
            self._put_fields("/analytic", t_ns, {
                "x_m": analytic[0], "y_m": analytic[1], "phi_rad": analytic[2],
                "delta_m": analytic[3], "divergence": p[:4] - analytic,
                "reconstruction_residual": p[:4] - np.asarray(row["reconstruction_p"]),
                "constraint_residual_m_s": row["constraint_residual"]})  # fmt: skip
        if t_ns >= self._next_scene_ns:  # the 3-D scene at SCENE_PERIOD_S: plenty to watch
            self._put("/tf", t_ns, self._frames(t_ns, p))
            self._put("/scene", t_ns, self._scene(t_ns, row))
            self._next_scene_ns = t_ns + round(SCENE_PERIOD_S * 1e9)

    def _frames(self, t_ns: int, p: FloatArray) -> dict[str, Any]:
        stamp = _time(t_ns)
        transforms = [{
            "timestamp": stamp, "parent_frame_id": "world", "child_frame_id": "sheet",
            "translation": {"x": float(p[0]), "y": float(p[1]), "z": 0.0},
            "rotation": _yaw_quat(float(p[2]))}]  # fmt: skip
        for k, side in enumerate(("left", "right")):
            transforms.append(
                {
                    "timestamp": stamp,
                    "parent_frame_id": "world",
                    "child_frame_id": f"{side}_fork",
                    "translation": {"x": (-self.b, self.b)[k], "y": 0.0, "z": self.r},
                    "rotation": _yaw_quat(-float(p[6 + k])),
                }
            )  # steering is clockwise
            transforms.append({
                "timestamp": stamp, "parent_frame_id": f"{side}_fork",
                "child_frame_id": f"{side}_wheel", "translation": {"x": 0.0, "y": 0.0, "z": 0.0},
                "rotation": _x_quat(float(p[4 + k]))})  # fmt: skip
        return {"transforms": transforms}

    def _scene(self, t_ns: int, row: dict[str, Any]) -> dict[str, Any]:
        stamp, zero = _time(t_ns), {"sec": 0, "nsec": 0}
        section = np.asarray(row["section"])
        sheet = {
            "timestamp": stamp, "frame_id": "world", "id": "sheet", "lifetime": zero,
            "frame_locked": False, "metadata": [],
            "lines": [{"type": 0, "pose": {"position": {"x": 0, "y": 0, "z": 0},
                                           "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
                       "thickness": 2.0, "scale_invariant": True,
                       "points": [{"x": float(a), "y": float(b), "z": float(c)}
                                  for a, b, c in section],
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
                             "size": {"x": 2 * self.r, "y": 2 * self.r, "z": 2 * self.r},
                             "color": {"r": 0.15, "g": 0.15, "b": 0.15, "a": 0.8}}],
                "lines": [], "arrows": [], "cubes": [], "cylinders": [], "triangles": [],
                "texts": [], "models": []})  # fmt: skip
        return {"deletions": [], "entities": [sheet, *wheels]}

    def close(self, summary: Summary | None, error: str | None = None) -> None:
        """Finish the file: the run's summary as metadata (null when there is none; wall-clock
        figures left out so that the file stays reproducible), `error` (why a run that wrote
        no summary stopped) as metadata "failure", then the summary section and footer."""
        if self.closed:
            return
        if error is not None:
            self._metadata("failure", {"error": error})
        clean = (
            None
            if summary is None
            else msgspec.structs.replace(summary, wall_time_s=None, real_time_factor=None)
        )
        self._metadata("summary", {"json": json_text(clean, indent=None)})
        self._writer.finish()
        self._file.close()
        os.replace(self.partial_path, self.path)
        self._mirror.complete = True
        self.closed = True
