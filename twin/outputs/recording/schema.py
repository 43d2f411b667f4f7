"""The recording's topics and their JSON schemas."""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from twin import __version__
from twin.core.errors import TwinError
from twin.outputs.recording.foxglove import load as load_foxglove

#: The 3-D scene (/tf, /scene) is written at 1 kHz, the signals at every sample: encoding the
#: scene at the twin's 5 kHz doubled the run time.
SCENE_PERIOD_S = 1e-3
LIBRARY = f"nipstwin {__version__}"


class RecordingError(TwinError):
    """A recording file is missing, not MCAP, or unreadable."""


def _schema(title: str, properties: dict[str, Any]) -> bytes:
    return json.dumps(
        {"title": title, "type": "object", "properties": properties}, sort_keys=True
    ).encode()


#: Foxglove's schemas of the 3-D topics (/tf, /scene), generated from Foxglove's own
#: definitions (`twin.outputs.recording.foxglove`).
FOXGLOVE_SCHEMAS: dict[str, dict[str, Any]] = load_foxglove()


def foxglove_schema(name: str) -> bytes:
    """A Foxglove schema as the recording registers it."""
    return json.dumps(FOXGLOVE_SCHEMAS[name], sort_keys=True).encode()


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
#: With `[sensing]`: the controller's observation (the /sheet/state fields) and each sensor's
#: reading as it arrived (a field per sensor, by its name), laid out from the first sample.
ESTIMATE_TOPIC, ESTIMATE_SCHEMA = "/estimate", "nipstwin.Estimate"
SENSORS_TOPIC, SENSORS_SCHEMA = "/sensors", "nipstwin.Sensors"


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
