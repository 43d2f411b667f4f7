"""`twin replay` (the Rerun replay of an MCAP archive) and `twin info` (what an archive holds)."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

from twin.cli.common import (
    EXIT_OK,
    WRITE_INSIDE_HELP,
    bad_input,
    port,
    print_table,
)
from twin.core.errors import ConfigError
from twin.engine.stop import stop_on_signals, stop_requested
from twin.outputs.outdir import check_output_file


def add(sub: Any) -> None:
    """Register replay and info on the `twin` parser's subcommands."""
    replay = sub.add_parser("replay", help="rebuild the Rerun recording of an MCAP archive")
    replay.set_defaults(func=_replay)
    replay.add_argument("file", type=Path)
    how = replay.add_mutually_exclusive_group(required=True)
    how.add_argument("--save", type=Path, metavar="OUT.rrd", help="write a .rrd file")
    how.add_argument("--spawn", action="store_true", help="open the native Rerun viewer")
    how.add_argument("--serve", action="store_true", help="serve it to the web viewer")
    replay.add_argument("--force", action="store_true", help=WRITE_INSIDE_HELP)
    replay.add_argument(
        "--web-port", type=port, metavar="PORT",
        help="--serve: the web viewer's port (default 9090, or a free one)",
    )  # fmt: skip
    info = sub.add_parser("info", help="scenario, duration, channels and summary of an MCAP")
    info.set_defaults(func=_info)
    info.add_argument("file", type=Path)


def _replay(args: argparse.Namespace) -> int:
    from twin.outputs.recording import RecordingError, read_recording
    from twin.outputs.rerun_view import serve, write_rrd

    if args.save is not None:
        check_output_file(args.save, "--save", inputs=[args.file], force=args.force)
    try:
        recording = read_recording(args.file)
    except RecordingError as exc:
        return bad_input(exc)
    try:
        recording.check_replayable()
    except RecordingError as exc:
        return bad_input(exc)
    if not recording.complete:
        print(f"twin: {args.file} is incomplete ({recording.error}); replaying what it holds",
              file=sys.stderr)  # fmt: skip
    if args.serve:
        viewer, stream = serve(recording, args.web_port)
        # Ctrl-C (or SIGTERM) stops serving, as it stops `twin run`: handled here, from before
        # the line that says the viewer is ready, not left to Python's default, which a process
        # started as a background job never gets (its shell hands it SIGINT ignored, and
        # Python then keeps it ignored).
        with stop_on_signals():
            print(f"serving {args.file} to the web viewer: open {viewer} in a browser on this "
                  "machine; Ctrl-C to stop", flush=True)  # fmt: skip
            while not stop_requested():  # the relay lives as long as `stream`
                time.sleep(0.2)
        stream.disconnect()
        return EXIT_OK
    if args.spawn:
        if sys.platform.startswith("linux") and not (
            os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        ):
            raise ConfigError(
                "replay --spawn opens the native viewer, which needs a display (neither DISPLAY "
                "nor WAYLAND_DISPLAY is set); use --serve for the web viewer, or --save FILE.rrd"
            )
        write_rrd(recording, None, sink="spawn")
        return EXIT_OK
    try:
        write_rrd(recording, args.save)
    except RecordingError as exc:
        return bad_input(exc)
    print(f"wrote {args.save}")
    return EXIT_OK


def _info(args: argparse.Namespace) -> int:
    from twin.outputs.recording import RecordingError, read_recording

    path = args.file
    try:
        rec = read_recording(path)
    except RecordingError as exc:
        return bad_input(exc)
    toml = rec.metadata.get("scenario", {}).get("toml", "")
    name = next((ln.split("=", 1)[1].strip().strip('"') for ln in toml.splitlines()
                 if ln.startswith("name")), "?")  # fmt: skip
    times = [t for ts in rec.times_ns.values() for t in ts]
    run = rec.metadata.get("run", {})
    if rec.foreign:
        print(f"  file        {path}  (not a recording of the twin: no nipstwin run metadata)")
        for topic, msgs in rec.messages.items():
            print(f"    {topic:<16} {len(msgs):>7} messages")
        return EXIT_OK
    print(f"  file        {path}{'' if rec.complete else f'  (incomplete: {rec.error})'}")
    print(f"  scenario    {name}   plant {run.get('plant', '?')}   sheet {run.get('sheet', '?')}")
    print(f"  duration    {max(times) * 1e-9 if times else 0.0:.6g} s simulated")
    print(f"  versions    {rec.metadata.get('versions', {})}")
    print("  channels")
    for topic, msgs in rec.messages.items():
        print(f"    {topic:<16} {len(msgs):>7} messages")
    summary = rec.summary
    if summary is None:
        print("  summary     (none: the run did not finish)")
    else:
        print_table(summary)
    return EXIT_OK
