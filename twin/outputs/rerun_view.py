"""The Rerun replay of a recording: built from the MCAP archive alone (`twin.outputs.recording`),
so a replay later shows exactly what `twin run` showed.

One timeline, `sim_time` (simulation seconds). Static geometry (platen, nip axes) is logged
once; every time series goes in bulk with `send_columns`; a blueprint opens the recording laid
out: the 3-D view (platen, steered wheels, the sheet's section at the nip line deforming,
slip arrows scaled to be seen, the buckle height) beside the paper's Fig. 5-8 signals, slip
per nip, traction against the normal force, the twin against the no-slip kinematics and against
the slip reconstruction.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import shutil
import socket
import sys
from pathlib import Path
from urllib.parse import quote

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from twin.outputs.recording.reader import Recording
from twin.outputs.recording.schema import ESTIMATE_TOPIC, SENSORS_TOPIC, TWIN_ONLY, RecordingError

TIMELINE = "sim_time"
#: Slip arrows: 1 mm/s of slip draws 20 mm long.
SLIP_ARROW_S = 20.0


def _recording_id(recording: Recording) -> str:
    """A stable id from the run's content, so the same MCAP gives the same replay id and two
    different runs (the twin and the analytic run of one scenario, say) never share one: the
    scenario, the run's plant and sheet, and its summary."""
    meta = recording.metadata
    text = json.dumps(
        [meta.get("scenario", {}), meta.get("run", {}), meta.get("summary", {})], sort_keys=True
    )
    return hashlib.sha256(text.encode()).hexdigest()[:32]


#: The time-series views (origin, title): every run's, the twin's own, and with `[sensing]`.
_VIEWS = (("/fig5", "Fig. 5 position errors"), ("/fig6", "Fig. 6 steering angles [deg]"),
          ("/fig7", "Fig. 7 wheel speeds [rad/s]"), ("/fig8", "Fig. 8 buckle delta [um]"),
          ("/controller", "controller: u and its signals (SI)"))  # fmt: skip
_TWIN_VIEWS = (("/slip", "slip at the nips [mm/s]"), ("/traction", "traction at the nips [N]"),
               ("/divergence", "twin - no-slip kinematics"),
               ("/residual", "twin - slip reconstruction"))  # fmt: skip
_SENSED_VIEWS = (("/estimate", "observed - truth (um, urad)"),
                 ("/sensors", "sensors: readings as they arrived (SI)"))  # fmt: skip


def blueprint(twin: bool, sensed: bool = False) -> rrb.Blueprint:
    views = (*_VIEWS, *(_TWIN_VIEWS if twin else ()), *(_SENSED_VIEWS if sensed else ()))
    series = [rrb.TimeSeriesView(origin=origin, name=name) for origin, name in views]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="/world", name="steerable nips"),
            rrb.Grid(*series),
            column_shares=[2, 3],
        ),
        collapse_panels=True,
    )


def _scalars(rec: rr.RecordingStream, path: str, t: np.ndarray, values: np.ndarray) -> None:
    rr.send_columns(
        path,
        indexes=[rr.TimeColumn(TIMELINE, duration=t)],
        columns=rr.Scalars.columns(scalars=values),
        recording=rec,
    )


def write_rrd(recording: Recording, path: Path | None, sink: str = "save") -> None:
    """Build the Rerun recording of an MCAP recording and send it to `sink`: "save" (to
    `path`) or "spawn" (a native viewer). The sink is chosen before anything is logged, so it
    receives it all. (`serve` keeps it for the web viewer.)"""
    partial = None if path is None else path.with_name(path.name + ".partial")
    try:
        _checked(recording, path, sink, partial)
    finally:  # a replay that failed leaves no partial .rrd behind
        if partial is not None:
            partial.unlink(missing_ok=True)


def serve(recording: Recording, web_port: int | None = None) -> tuple[str, rr.RecordingStream]:
    """The Rerun recording of an MCAP recording held by a Rerun relay (gRPC) in this
    process, and the web viewer served over HTTP connected to it (on `web_port`; None: 9090,
    or a free port when 9090 is taken; 0: a free port). Returns the viewer's address and the
    stream: the relay lives as long as the stream, so the caller keeps it while it serves."""
    url, rec = _checked(recording, None, "serve", None)
    port = web_port if web_port else _free_port(9090 if web_port is None else 0)
    rr.serve_web_viewer(web_port=port, open_browser=False, connect_to=url)
    return f"http://localhost:{port}/?url={quote(str(url), safe='')}", rec


def _free_port(preferred: int) -> int:
    """`preferred` if nothing listens on it on this machine, else a port the system picks."""
    for port in (preferred, 0):
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
            try:
                probe.bind(("127.0.0.1", port))
            except OSError:
                continue
            return int(probe.getsockname()[1])
    raise OSError("no free port for the web viewer")


def _checked(recording: Recording, path: Path | None, sink: str,
             partial: Path | None) -> tuple[str | None, rr.RecordingStream]:  # fmt: skip
    """`_write` of a recording of the twin with every channel it draws; a message that does
    not hold what the twin writes is a `RecordingError` naming the file, not a traceback."""
    recording.check_replayable()
    try:
        return _write(recording, path, sink, partial)
    except (KeyError, IndexError, ValueError, TypeError) as exc:
        raise RecordingError(
            f"{str(recording.path)!r} cannot be replayed: a message does not hold what the "
            f"twin writes ({type(exc).__name__}: {exc})"
        ) from exc


def _write(recording: Recording, path: Path | None, sink: str,
           partial: Path | None) -> tuple[str | None, rr.RecordingStream]:  # fmt: skip
    """The recording logged to its sink (`write_rrd`); the gRPC URL for "serve", and the
    stream."""
    run = recording.metadata.get("run", {})
    b, r = float(run.get("nip_half_span_m", "0.1")), float(run.get("wheel_radius_m", "0.02"))
    twin = all(topic in recording.messages for topic in TWIN_ONLY)
    rec = rr.RecordingStream("nipstwin", recording_id=_recording_id(recording))
    url = None
    if sink == "spawn":
        rr.spawn(executable_path=viewer_executable(), recording=rec)
    elif sink == "serve":
        url = rec.serve_relay(grpc_port=0)
    elif path is not None and partial is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        rec.save(partial)  # renamed into place once complete: never a partial .rrd at `path`
    else:
        raise ValueError("write_rrd: sink 'save' needs a path")
    sensed = ESTIMATE_TOPIC in recording.messages
    rec.send_blueprint(blueprint(twin, sensed))
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log("world/platen", rr.Boxes3D(centers=[[0, 0, -0.0005]], half_sizes=[[0.25, 0.25, 0.0005]],
                                       colors=[[200, 205, 210, 80]]), static=True)  # fmt: skip

    t = recording.time_s("/sheet/state")
    state = {k: recording.column("/sheet/state", k) for k in ("x_m", "y_m", "phi_rad", "delta_m")}
    ref = {k: recording.column("/reference", k) for k in ("x_m", "y_m", "phi_rad", "delta_m")}
    _scalars(rec, "fig5/x_minus_xd_mm", t, (state["x_m"] - ref["x_m"]) * 1e3)
    _scalars(rec, "fig5/y_minus_yd_mm", t, (state["y_m"] - ref["y_m"]) * 1e3)
    _scalars(rec, "fig5/phi_minus_phid_deg", t, np.degrees(state["phi_rad"] - ref["phi_rad"]))
    steer = recording.column("/wheels", "steer_rad")
    roll_rate = recording.column("/wheels", "roll_rate_rad_s")
    roll = recording.column("/wheels", "roll_rad")
    for k in range(2):
        _scalars(rec, f"fig6/phi{k + 1}", t, np.degrees(steer[:, k]))
        _scalars(rec, f"fig7/th{k + 1}dot", t, roll_rate[:, k])
    _scalars(rec, "fig8/delta", t, state["delta_m"] * 1e6)
    _scalars(rec, "fig8/delta_d", t, ref["delta_m"] * 1e6)
    # The controller's command and whatever signals it named, each component a series.
    controller = recording.messages.get("/controller", [])
    tc = recording.time_s("/controller")
    for name in sorted(controller[0]) if controller else []:
        values = recording.column("/controller", name)
        if values.ndim == 1:
            _scalars(rec, f"controller/{name}", tc, values)
        else:
            for i in range(values.shape[1]):
                _scalars(rec, f"controller/{name}/{i}", tc, values[:, i])

    if sensed:  # what the controller observed against the truth, and what the sensors read
        scale = {"x_m": 1e6, "y_m": 1e6, "phi_rad": 1e6, "delta_m": 1e6}
        te = recording.time_s(ESTIMATE_TOPIC)
        for key, factor in scale.items():
            _scalars(rec, f"estimate/{key.rsplit('_', 1)[0]}", te,
                     (recording.column(ESTIMATE_TOPIC, key) - state[key]) * factor)  # fmt: skip
        readings = recording.messages.get(SENSORS_TOPIC, [])
        ts = recording.time_s(SENSORS_TOPIC)
        for name in sorted(readings[0]) if readings else []:
            _scalars(rec, f"sensors/{name}", ts, recording.column(SENSORS_TOPIC, name))

    # The 3-D scene: wheels steered and rolling, the sheet's section at the nip line.
    for k, side in enumerate(("left", "right")):
        x = (-b, b)[k]
        yaw = -steer[:, k]  # steering angles are clockwise
        roll_q = np.stack([np.sin(roll[:, k] / 2), np.zeros_like(t), np.zeros_like(t),
                           np.cos(roll[:, k] / 2)], axis=1)  # fmt: skip
        rr.send_columns(
            f"world/{side}_fork",
            indexes=[rr.TimeColumn(TIMELINE, duration=t)],
            columns=rr.Transform3D.columns(
                translation=np.tile([x, 0.0, r], (len(t), 1)),
                quaternion=np.stack(
                    [np.zeros_like(t), np.zeros_like(t), np.sin(yaw / 2), np.cos(yaw / 2)], axis=1
                ),
            ),
            recording=rec,
        )
        rr.send_columns(
            f"world/{side}_fork/wheel",
            indexes=[rr.TimeColumn(TIMELINE, duration=t)],
            columns=rr.Transform3D.columns(quaternion=roll_q),
            recording=rec,
        )
        rec.log(f"world/{side}_fork/wheel/tyre", rr.Ellipsoids3D(half_sizes=[[r, r, r]],
                colors=[[170, 170, 180, 255]], fill_mode="Solid"), static=True)  # fmt: skip
        heading = np.stack([np.sin(steer[:, k]), np.cos(steer[:, k]), np.zeros_like(t)], axis=1)
        rr.send_columns(
            f"world/{side}_heading",
            indexes=[rr.TimeColumn(TIMELINE, duration=t)],
            columns=rr.Arrows3D.columns(
                vectors=0.03 * heading, origins=np.tile([x, 0, 2 * r], (len(t), 1))
            ),
            recording=rec,
        )
    sections = [np.array([[p["x"], p["y"], p["z"]] for p in m["entities"][0]["lines"][0]["points"]])
                for m in recording.messages["/scene"]]  # fmt: skip
    exaggerate = np.array([1.0, 1.0, 50.0])  # the buckle is tenths of a millimetre high
    rr.send_columns(
        "world/sheet_section",
        indexes=[rr.TimeColumn(TIMELINE, duration=recording.time_s("/scene"))],
        columns=rr.LineStrips3D.columns(strips=[s * exaggerate for s in sections]).partition(
            [1] * len(sections)
        ),
        recording=rec,
    )
    rec.log("world/sheet_section", rr.AnyValues(note="height drawn 50x"), static=True)

    if twin:
        along = recording.column("/nips", "slip_along_m_s")
        across = recording.column("/nips", "slip_across_m_s")
        for k in range(2):
            _scalars(rec, f"slip/nip{k + 1}_along", t, along[:, k] * 1e3)
            _scalars(rec, f"slip/nip{k + 1}_across", t, across[:, k] * 1e3)
            s, c = np.sin(steer[:, k]), np.cos(steer[:, k])
            east = along[:, k] * s + across[:, k] * c
            north = along[:, k] * c - across[:, k] * s
            world = np.stack([east, north, np.zeros_like(t)], axis=1)
            rr.send_columns(
                f"world/slip_nip{k + 1}",
                indexes=[rr.TimeColumn(TIMELINE, duration=t)],
                columns=rr.Arrows3D.columns(
                    vectors=SLIP_ARROW_S * world, origins=np.tile([(-b, b)[k], 0, 0], (len(t), 1))
                ),
                recording=rec,
            )
        height = recording.column("/sheet/buckle", "height_m")
        _scalars(rec, "fig8/buckle_height_x0.01", t, height * 1e6 * 0.01)
        div = recording.column("/analytic", "divergence")
        _scalars(rec, "divergence/x_um", t, div[:, 0] * 1e6)
        _scalars(rec, "divergence/y_um", t, div[:, 1] * 1e6)
        _scalars(rec, "divergence/phi_urad", t, div[:, 2] * 1e6)
        _scalars(rec, "divergence/delta_um", t, div[:, 3] * 1e6)
        nip = recording.messages.get("/nips", [{}])[0]
        if "traction_along_n" in nip:  # recordings from before the creep law lack these
            for k in range(2):
                for q in ("along", "across"):
                    force = recording.column("/nips", f"traction_{q}_n")[:, k]
                    _scalars(rec, f"traction/nip{k + 1}_{q}", t, force)
            normal = recording.column("/nips", "normal_force_n")
            for k in range(2):
                _scalars(rec, f"traction/nip{k + 1}_normal", t, normal[:, k])
        if "reconstruction_residual" in recording.messages.get("/analytic", [{}])[0]:
            res = recording.column("/analytic", "reconstruction_residual")
            for i, name in enumerate(("x_um", "y_um", "phi_urad", "delta_um")):
                _scalars(rec, f"residual/{name}", t, res[:, i] * 1e6)
    try:
        rec.flush()
        if sink == "save" and path is not None and partial is not None:
            rec.disconnect()  # closes the file
    except RuntimeError as exc:  # Rerun's file writer gave up: say why, as the OS would
        raise _writer_failure(exc, partial) from exc
    if sink == "save" and path is not None and partial is not None:
        os.replace(partial, path)
    return url, rec


def _writer_failure(exc: RuntimeError, partial: Path | None) -> OSError:
    """Rerun's file writer reports a failed write as a RuntimeError without a cause: a full
    disk (the commonest) is named as ENOSPC on the file, anything else as EIO."""
    if partial is None:
        return OSError(errno.EIO, f"the Rerun recording could not be sent: {exc}")
    free = shutil.disk_usage(partial.parent).free
    code = errno.ENOSPC if free < 2**20 else errno.EIO
    return OSError(code, os.strerror(code), str(partial.with_name(partial.name[:-8])))


def viewer_executable() -> str | None:
    """The Rerun viewer the package installed beside this interpreter (a virtual
    environment's bin/, which need not be on PATH); None: look it up on PATH."""
    beside = Path(sys.executable).parent / "rerun"
    return str(beside) if beside.is_file() else None
