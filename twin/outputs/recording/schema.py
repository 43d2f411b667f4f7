"""The recording's topics and their JSON schemas."""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from twin import __version__
from twin.core.errors import TwinError

#: The 3-D scene (/tf, /scene) is written at 1 kHz, the signals at every sample: encoding the
#: scene at the twin's 5 kHz doubled the run time.
SCENE_PERIOD_S = 1e-3
LIBRARY = f"nipstwin {__version__}"


class RecordingError(TwinError):
    """A recording file is missing, not MCAP, or unreadable."""


def _numbers(*names: str) -> dict[str, Any]:
    return {n: {"type": "number"} for n in names}


def _pairs(*names: str) -> dict[str, Any]:
    return {n: {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}
            for n in names}  # fmt: skip


def _schema(title: str, properties: dict[str, Any]) -> bytes:
    return json.dumps(
        {"title": title, "type": "object", "properties": properties}, sort_keys=True
    ).encode()


_VEC3 = {"type": "object", "properties": _numbers("x", "y", "z")}
_QUAT = {"type": "object", "properties": _numbers("x", "y", "z", "w")}
_TIME = {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}
_POSE = {"type": "object", "properties": {"position": _VEC3, "orientation": _QUAT}}
_COLOR = {"type": "object", "properties": _numbers("r", "g", "b", "a")}
FOXGLOVE_SCHEMAS: dict[str, dict[str, Any]] = {
    "foxglove.FrameTransforms": {
        "transforms": {"type": "array", "items": {"type": "object", "properties": {
            "timestamp": _TIME, "parent_frame_id": {"type": "string"},
            "child_frame_id": {"type": "string"}, "translation": _VEC3, "rotation": _QUAT}}},
    },
    "foxglove.SceneUpdate": {
        "deletions": {"type": "array"},
        "entities": {"type": "array", "items": {"type": "object", "properties": {
            "timestamp": _TIME, "frame_id": {"type": "string"}, "id": {"type": "string"},
            "lifetime": _TIME, "frame_locked": {"type": "boolean"},
            "metadata": {"type": "array"}, "lines": {"type": "array"},
            "spheres": {"type": "array"}, "arrows": {"type": "array"},
            "cubes": {"type": "array"}, "cylinders": {"type": "array"},
            "triangles": {"type": "array"}, "texts": {"type": "array"},
            "models": {"type": "array"}}}},
    },
}  # fmt: skip

#: topic -> (schema name, {field: shape}); shape () is a number, (2,) a pair per nip.
TOPICS: dict[str, tuple[str, dict[str, tuple[int, ...]]]] = {
    "/sheet/state": ("nipstwin.SheetState", {
        "x_m": (), "y_m": (), "phi_rad": (), "delta_m": (),
        "xdot_m_s": (), "ydot_m_s": (), "phidot_rad_s": (), "deltadot_m_s": ()}),
    "/reference": ("nipstwin.Reference", {
        "x_m": (), "y_m": (), "phi_rad": (), "delta_m": (),
        "xdot_m_s": (), "ydot_m_s": (), "phidot_rad_s": (), "deltadot_m_s": ()}),
    "/wheels": ("nipstwin.Wheels", {
        "roll_rad": (2,), "steer_rad": (2,), "roll_rate_rad_s": (2,), "steer_rate_rad_s": (2,)}),
    "/nips": ("nipstwin.NipContacts", {
        "normal_force_n": (2,), "slip_along_m_s": (2,), "slip_across_m_s": (2,),
        "slip_ratio": (2,), "sliding": (2,), "lost_contact": (2,),
        "traction_along_n": (2,), "traction_across_n": (2,)}),
    "/sheet/buckle": ("nipstwin.Buckle", {"delta_m": (), "height_m": ()}),
    "/analytic": ("nipstwin.AnalyticSideBySide", {
        "x_m": (), "y_m": (), "phi_rad": (), "delta_m": (),
        "divergence": (4,), "reconstruction_residual": (4,), "constraint_residual_m_s": (4,)}),
}  # fmt: skip
TWIN_ONLY = ("/nips", "/sheet/buckle", "/analytic")
#: The controller's topic: u and the signals its controller names (scalars or 1-D), laid out
#: from the first sample (`McapRecorder.write`); a signal arrives under its own name.
CONTROLLER_TOPIC, CONTROLLER_SCHEMA = "/controller", "nipstwin.Controller"


def controller_fields(signals: dict[str, Any]) -> dict[str, tuple[int, ...]]:
    """The /controller message's fields for a controller's signals; u is the command."""
    if "u" in signals:
        raise RecordingError("a controller signal may not be called 'u' (the command's name)")
    return {"u": (4,), **{k: np.shape(v) for k, v in signals.items()}}


def _signal_schema(name: str, fields: dict[str, tuple[int, ...]]) -> bytes:
    props: dict[str, Any] = {}
    for key, shape in fields.items():
        props[key] = (
            {"type": "number"} if shape == ()
            else {"type": "array", "items": {"type": "number"}, "minItems": shape[0],
                  "maxItems": shape[0]}
        )  # fmt: skip
    return _schema(name, props)
